// osgclouds_bench render: what each mode costs per frame through OSG, headless on OSMesa.
//
// The procedural field (400 x 400 x 50 cells over 400 km x 400 km x 10 km by default) in a
// CloudNode, seen from a fixed camera 14 km up looking 43 degrees down across the cloud deck
// (45 degree field of view), lit by a sun 30 degrees up. A file (--volume) is seen from the same
// direction, framed on its cloudy cells (makeView). For each mode (CloudMode::preset):
//   1. its own CloudNode (under an osg::Switch with the others) renders until the mode's light is
//      uploaded (relight_ms is that light's compute time on the lighting worker);
//   2. warm-up rounds, then rounds of one timed frame per mode (frame_ms_median, _p95, _max:
//      viewer frame plus glFinish, into a 32-bit float colour buffer so the image can be
//      measured), so a drift of the machine's speed falls on every mode alike;
//   3. the last frame is held to a reference render of the same light with 512 fixed steps, no
//      skipping, no early exit and no jitter: image_error = sqrt(mean((image - ref)^2)) /
//      mean(ref) over the pixels either image covers (alpha > 1e-3), radiance channel;
//      cloud_fraction is the share of the frame's pixels whose cloud alpha exceeds 0.01.
// Then every mode but naive is held to the physics: their lighting and phase on the bench's
// small cloud (PhysicsScene.h) against the path tracer's full multiple scattering
// (pt_image_error, pt_mean_ratio). And the sun-change run: the default mode while the sun moves
// every frame (--sun-changes, --sun-step), each frame timed, then frames until the uploaded
// light is the one of the final sun.
//
// The frame times are llvmpipe's on this machine's CPU cores, which the lighting worker shares:
// compare them with each other (ratios in one run), not with the paper's GPU.
#include "BenchCommon.h"
#include "RenderShared.h"

#include <osgClouds/VolumeFile>
#include "Commands.h"
#include "PhysicsScene.h"

#include <headless/HeadlessViewer.h>

#include <osgClouds/CloudEffects>
#include <osgClouds/CloudNode>
#include <osgClouds/GridSampling>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/WrfReader>
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>
#include <osgClouds/reference/ReferenceRenderer>
#include <osgClouds/CloudTechnique>

#include <osg/Image>
#include <osg/Switch>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <iostream>
#include <limits>
#include <sstream>
#include <thread>

namespace bench
{
using namespace osgClouds;
using namespace renderbench;

namespace
{
// The paper's Table 1 (Intel HD Graphics, 2016; 400 x 400 x 50 WRF volume).
struct PaperFps
{
    const char* mode;
    double fps;
};
const PaperFps kPaperTable1[] = {{"rtrc", 19.4}, {"cvvr", 23.2}, {"paper", 25.8}};

// A figure of the table: printf's format, or "-" for none (not computed, or nothing to compare).
std::string tableNumber(double v, const char* format)
{
    if (!std::isfinite(v))
        return "-";
    char buf[64];
    std::snprintf(buf, sizeof(buf), format, v);
    return buf;
}

struct ModeResult
{
    CloudMode mode;
    double relightMs = 0.0;
    headless::FrameStats stats;
    double imageError = std::numeric_limits<double>::quiet_NaN();
    double coverage = 0.0;
    /** Share of the frame's pixels where the clouds' own alpha (1 - transmittance) exceeds 0.01. */
    double cloudFraction = 0.0;
    bool finite = true;
    double ptImageError = std::numeric_limits<double>::quiet_NaN();
    double ptMeanRatio = std::numeric_limits<double>::quiet_NaN();
    /** Samples marched per pixel (skipped ones not counted), from the CPU view pass of the same
     *  light and settings over every 4th pixel on both axes: the work, independent of the machine. */
    double samplesPerPixel = 0.0;
    std::string png;
    /** At the view 2 km from a cloud's edge (edgeView): highFrequencyShare, and its PNG. */
    double highFrequencyShare = std::numeric_limits<double>::quiet_NaN();
    std::string edgePng;
};

// The CPU view pass's samples per pixel for camera (every 4th pixel on both axes).
double samplesPerPixel(const CloudVolume& volume, const LightVolume& light, const RenderSettings& s,
                       const ReferenceCamera& camera)
{
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(volume, light, s);
    if (!r->valid())
        return std::numeric_limits<double>::quiet_NaN();
    double sum = 0.0;
    long n = 0;
    for (int y = 2; y < camera.height; y += 4)
        for (int x = 2; x < camera.width; x += 4)
        {
            sum += r->marchRay(camera.eye, camera.rayDirection(x, y), r->pixelOffset(x, y)).steps;
            ++n;
        }
    return n ? sum / double(n) : 0.0;
}

RenderSettings referenceSettings(const RenderSettings& mode, int steps)
{
    RenderSettings r = mode;
    r.steps = steps;
    r.stepCells = 0.0;
    r.skipEmpty = false;
    r.tightBounds = false;
    r.earlyExitTransmittance = 0.0;
    r.jitter = false;
    return r;
}

void applyOverrides(const RenderOptions& o, CloudMode& mode)
{
    mode.effects.sceneDepth = o.sceneDepth;
    if (o.lightDownsample > 0)
        mode.lightModel.downsample = o.lightDownsample;
    if (o.photons > 0 && mode.lightModel.photons > 0)
        mode.lightModel.photons = int(o.photons);
    RenderSettings& s = mode.renderSettings;
    if (o.detail)
    {
        s.detailStrength = o.detailStrength;
        s.detailScale = o.detailScale;
    }
    if (mode.name == "naive")
        return;
    if (std::isfinite(o.stepCells))
        s.stepCells = o.stepCells;
    if (o.skipBlock == 0)
        s.skipEmpty = false;
    if (o.noTightBounds)
        s.tightBounds = false;
    else if (o.skipBlock > 0)
        s.skipBlock = o.skipBlock;
    if (std::isfinite(o.earlyExit))
        s.earlyExitTransmittance = o.earlyExit;
    if (o.msOctaves >= 0)
        s.msOctaves = o.msOctaves;
    if (std::isfinite(o.msEnergy))
        s.msEnergy = o.msEnergy;
    if (std::isfinite(o.msExtinction))
        s.msExtinction = o.msExtinction;
    if (std::isfinite(o.msAnisotropy))
        s.msAnisotropy = o.msAnisotropy;
    if (o.maxSteps > 0)
        s.steps = o.maxSteps;
    if (o.noJitter)
    {
        s.jitter = false;
        mode.effects.jitter = false;
    }
}

// One mode's node, lit and ready (the scene holds one per mode under a Switch, so that the frame
// times of all modes are taken in interleaved rounds, each mode's lighting computed once).
struct ModeNode
{
    ModeResult result;
    osg::ref_ptr<CloudNode> node;
};

ModeNode makeModeNode(const RenderOptions& o, const CloudVolume& volume, const osg::Vec3d& sun,
                      const std::string& name)
{
    ModeNode m;
    ModeResult& r = m.result;
    if (!CloudMode::preset(name, r.mode))
        throw UsageError("unknown mode '" + name + "' (known: " + joined(CloudMode::presetNames()) + ")");
    r.mode.lightModel.threads = o.lightThreads;
    applyOverrides(o, r.mode);
    m.node = new CloudNode;
    m.node->setName(name);
    // Each mode is lit while nothing renders (lightMode): at the render's priority, so that
    // relight_ms is the relight's own time. The sun run sets --light-priority.
    m.node->getLightingEngine()->setWorkerPriority(LightingEngine::PRIORITY_NORMAL);
    m.node->setMode(r.mode);
    // The haze fades to the PNG's sky (writeComposite scales the clouds' radiance by 2.5).
    if (o.visibilityKm > 0.0)
        m.node->setHaze(3.912 / (o.visibilityKm * 1000.0), osg::Vec3d(0.7, 0.75, 0.8) / 2.5);
    m.node->setVolume(&volume);
    m.node->setSunDirection(sun);
    return m;
}

// Renders with only child `index` of the switch on until its node has the light of its mode.
void lightMode(const RenderOptions& o, headless::HeadlessViewer& harness, osg::Switch& modes,
               unsigned int index, ModeNode& m, const ReferenceCamera& camera)
{
    modes.setSingleChildOn(index);
    CloudNode& node = *m.node;
    const LightModel wanted = node.getEffectiveLightModel();
    // One frame hands the volume and the sun to the engine; the relight then runs on an idle
    // machine (relight_ms is its own time), and the frames after it upload the light.
    if (!harness.renderFrame())
        throw std::runtime_error("the frame failed");
    node.getLightingEngine()->waitIdle(600000.0);
    const bool lit = renderUntil(harness,
                                 [&]()
                                 {
                                     const LightVolume* l = node.getTechnique()->getLight();
                                     return node.getUploadedGeneration() > 0 && l && l->getModel() == wanted;
                                 });
    if (!lit)
        throw std::runtime_error(m.result.mode.name + ": no light within 600 s");
    m.result.relightMs = node.getTechnique()->getLight()->getComputeMs();
    m.result.samplesPerPixel = samplesPerPixel(*node.getDrawnVolume(), *node.getTechnique()->getLight(),
                                               node.getEffectiveRenderSettings(), camera);
    progress(o, m.result.mode.name + ": lit in " + Json::number(m.result.relightMs) + " ms");
}

// The mode's frame against its 512-step reference, and its PNG.
void measureImage(const RenderOptions& o, headless::HeadlessViewer& harness, osg::Switch& modes,
                  unsigned int index, ModeNode& m)
{
    modes.setSingleChildOn(index);
    ModeResult& r = m.result;
    if (!harness.renderFrame())
        throw std::runtime_error("the frame failed");
    const FloatFrame image = readFrame(harness);
    r.finite = image.finite;
    r.cloudFraction = cloudFraction(image);
    if (!o.outDir.empty())
    {
        r.png = (std::filesystem::path(o.outDir) / ("render_" + r.mode.name + ".png")).string();
        if (!writeComposite(image, r.png))
            r.png.clear();
    }
    m.node->setRenderSettings(referenceSettings(r.mode.renderSettings, o.referenceSteps));
    if (!harness.renderFrame())
        throw std::runtime_error("the reference frame failed");
    const FloatFrame reference = readFrame(harness);
    r.imageError = relativeRmse(image, reference, &r.coverage);
    m.node->setRenderSettings(r.mode.renderSettings);
    progress(o, r.mode.name + ": image error " + Json::number(r.imageError));
}

Json frameJson(const headless::FrameStats& st)
{
    Json j;
    j.field("frames", int(st.frames))
        .field("median", st.medianMs)
        .field("p95", st.p95Ms)
        .field("max", st.maxMs)
        .field("min", st.minMs);
    return j;
}

} // namespace

int runRender(osg::ArgumentParser& args)
{
    const RenderOptions o = parseRenderOptions(args);
    if (!o.outDir.empty())
        std::filesystem::create_directories(o.outDir);

    ProceduralCumulusParams field;
    field.nx = o.nx;
    field.ny = o.ny;
    field.nz = o.nz;
    std::string error;
    osg::ref_ptr<const CloudVolume> volume;
    if (!o.volumeFile.empty())
    {
        // A file: WRF output (.nc), OpenVDB (.vdb), or anything osgDB reads holding clouds.
        progress(o, "reading " + o.volumeFile);
        volume = readVolumeFile(o.volumeFile, error);
    }
    else
    {
        progress(o, "building the " + std::to_string(o.nx) + " x " + std::to_string(o.ny) + " x " +
                        std::to_string(o.nz) + " field");
        volume = makeProceduralCumulus(field, &error);
    }
    if (!volume)
        throw std::runtime_error(error);
    const VolumeGrid& grid = volume->getGrid();
    const osg::BoundingBoxd gridBox = grid.bounds();
    const osg::Vec3d gridSize(gridBox.xMax() - gridBox.xMin(), gridBox.yMax() - gridBox.yMin(),
                              gridBox.zMax() - gridBox.zMin());

    // A software GL's threads are fixed when its first context is made: before the harness.
    if (o.renderThreads > 0)
        setenv("LP_NUM_THREADS", std::to_string(o.renderThreads).c_str(), 1);
    headless::HeadlessViewer::Settings hs;
    hs.width = o.width;
    hs.height = o.height;
    hs.colorType = GL_FLOAT;
    osg::ref_ptr<headless::HeadlessViewer> harness = new headless::HeadlessViewer(hs);
    if (!harness->valid())
        throw std::runtime_error("no headless context: " + harness->getError());
    osg::Camera* camera = harness->getCamera();
    camera->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
    const double aspect = double(o.width) / double(o.height);
    const View framing = makeView(*volume, o.volumeFile.empty() ? &field : nullptr, aspect);
    const osg::Vec3d forward = framing.center - framing.eye;
    const double downDeg = osg::RadiansToDegrees(std::asin(-forward.z() / forward.length()));
    ReferenceCamera view;
    view.eye = framing.eye;
    view.center = framing.center;
    view.fovyDeg = framing.fovyDeg;
    view.width = o.width;
    view.height = o.height;
    camera->setViewMatrix(osg::Matrixd::lookAt(framing.eye, framing.center, osg::Vec3d(0.0, 0.0, 1.0)));
    camera->setProjectionMatrix(
        osg::Matrixd::perspective(framing.fovyDeg, aspect, framing.zNear, framing.zFar));

    // One node per mode under a switch: each is lit once, then the frame times are taken in
    // rounds (one frame of each mode a round), so the machine's drift falls on every mode alike.
    const osg::Vec3d sun0 = sunDirection(o.elevationDeg, o.azimuthDeg);
    osg::ref_ptr<osg::Switch> modes = new osg::Switch;
    std::vector<ModeNode> nodes;
    for (const std::string& m : o.modes)
    {
        nodes.push_back(makeModeNode(o, *volume, sun0, m));
        modes->addChild(nodes.back().node.get(), false);
    }
    harness->setSceneData(modes.get());
    for (unsigned int i = 0; i < nodes.size(); ++i)
        lightMode(o, *harness, *modes, i, nodes[i], view);
    for (unsigned int w = 0; w < o.warmup; ++w)
        for (unsigned int i = 0; i < nodes.size(); ++i)
        {
            modes->setSingleChildOn(i);
            harness->renderFrame();
        }
    progress(o,
             "timing " + std::to_string(o.frames) + " rounds of " + std::to_string(nodes.size()) + " modes");
    std::vector<std::vector<double>> times(nodes.size());
    for (unsigned int f = 0; f < o.frames; ++f)
        for (unsigned int i = 0; i < nodes.size(); ++i)
        {
            modes->setSingleChildOn(i);
            if (!harness->renderFrame())
                throw std::runtime_error("a timed frame failed");
            times[i].push_back(harness->getLastFrameMs());
        }
    std::vector<ModeResult> results;
    for (unsigned int i = 0; i < nodes.size(); ++i)
    {
        nodes[i].result.stats = headless::summarizeFrameTimes(times[i]);
        measureImage(o, *harness, *modes, i, nodes[i]);
    }
    // The detail's figures: every mode at the view 2 km from a cloud's edge, then the main view
    // again; the coarse columns' optical depth with the detail.
    const View edge = edgeView(*volume);
    if (!edge.framed.empty())
    {
        camera->setViewMatrix(osg::Matrixd::lookAt(edge.eye, edge.center, osg::Vec3d(0.0, 0.0, 1.0)));
        camera->setProjectionMatrix(osg::Matrixd::perspective(edge.fovyDeg, aspect, edge.zNear, edge.zFar));
        for (unsigned int i = 0; i < nodes.size(); ++i)
        {
            modes->setSingleChildOn(i);
            if (!harness->renderFrame())
                throw std::runtime_error("the edge view's frame failed");
            const FloatFrame image = readFrame(*harness);
            ModeResult& r = nodes[i].result;
            r.highFrequencyShare = highFrequencyShare(image);
            if (!o.outDir.empty())
            {
                r.edgePng = (std::filesystem::path(o.outDir) / ("edge_" + r.mode.name + ".png")).string();
                if (!writeComposite(image, r.edgePng))
                    r.edgePng.clear();
            }
        }
        camera->setViewMatrix(osg::Matrixd::lookAt(framing.eye, framing.center, osg::Vec3d(0.0, 0.0, 1.0)));
        camera->setProjectionMatrix(
            osg::Matrixd::perspective(framing.fovyDeg, aspect, framing.zNear, framing.zFar));
    }
    RenderSettings detailSettings;
    detailSettings.detailStrength = o.detailStrength;
    detailSettings.detailScale = o.detailScale;
    const double tauChange = o.detail ? columnTauChange(*volume, detailSettings) : 0.0;
    for (ModeNode& m : nodes)
        results.push_back(m.result);

    // The physics: the Table 1 modes on the small cloud against the path tracer.
    if (o.ptPaths > 0)
    {
        PhysicsSceneSettings ps;
        ps.width = o.ptWidth;
        ps.height = o.ptHeight;
        ps.paths = std::uint64_t(o.ptPaths);
        ps.singleScatterControl = false;
        progress(o, "path tracing the small cloud (" + std::to_string(ps.width) + " x " +
                        std::to_string(ps.height) + ", " + std::to_string(ps.paths) + " paths a pixel)");
        const PhysicsScene scene = makePhysicsScene(ps);
        for (ModeResult& r : results)
        {
            if (r.mode.name == "naive")
                continue;
            LightModel model = r.mode.lightModel;
            model.threads = 0;
            const ModeImage mi = scene.evaluate(model, r.mode.effects.phase, &r.mode.renderSettings);
            r.ptImageError = mi.vsFull.relRmse;
            r.ptMeanRatio = mi.vsFull.meanRatio;
        }
    }

    SunRun sun;
    if (o.sunChanges > 0)
    {
        progress(o, "sun run: " + std::to_string(o.sunChanges) + " changes of " + Json::number(o.sunStepDeg) +
                        " degrees, one a frame");
        // The default mode's node alone (the others are let go: their lights and textures).
        osg::ref_ptr<CloudNode> node;
        for (ModeNode& m : nodes)
            if (m.result.mode.name == "default")
                node = m.node;
        if (!node.valid())
        {
            ModeNode m = makeModeNode(o, *volume, sun0, "default");
            node = m.node;
        }
        nodes.clear();
        modes = nullptr;
        harness->setSceneData(node.get());
        sun = runSunChanges(o, *harness, *node);
    }

    auto find = [&](const std::string& name) -> const ModeResult*
    {
        for (const ModeResult& r : results)
            if (r.mode.name == name)
                return &r;
        return nullptr;
    };
    const ModeResult* naive = find("naive");
    const ModeResult* def = find("default");
    const ModeResult* rtrc = find("rtrc");
    const ModeResult* paper = find("paper");
    const ModeResult* octaves = find("octaves");
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double speedup = naive && def ? naive->stats.medianMs / def->stats.medianMs : nan;
    const double paperOverRtrc = rtrc && paper ? paper->stats.medianMs / rtrc->stats.medianMs : nan;
    // The scattered light's price: default's frame and relight against the default before it.
    const double defaultOverOctaves = def && octaves ? def->stats.medianMs / octaves->stats.medianMs : nan;
    const double relightOverOctaves = def && octaves ? def->relightMs / octaves->relightMs : nan;
    const unsigned int glErrors = harness->getGLErrorCount();

    if (o.json)
    {
        std::vector<Json> modeJson;
        for (const ModeResult& r : results)
        {
            const RenderSettings& s = r.mode.renderSettings;
            Json j;
            j.field("mode", r.mode.name)
                .field("lighting", LightModel::modeName(r.mode.lightModel.mode))
                .field("phase", CloudEffects::phaseName(r.mode.effects.phase))
                .field("steps", s.steps)
                .field("step_cells", s.stepCells)
                .field("skip_empty", s.skipEmpty)
                .field("early_exit_transmittance", s.earlyExitTransmittance)
                .field("jitter", s.jitter)
                .field("frame_ms_median", r.stats.medianMs)
                .field("frame_ms_p95", r.stats.p95Ms)
                .field("frame_ms_max", r.stats.maxMs)
                .field("fps", 1000.0 / r.stats.medianMs)
                .field("relight_ms", r.relightMs)
                .field("samples_per_pixel", r.samplesPerPixel)
                .field("image_error", r.imageError)
                .field("high_frequency_share", r.highFrequencyShare)
                .field("coverage", r.coverage)
                .field("cloud_fraction", r.cloudFraction)
                .field("finite", r.finite);
            if (std::isfinite(r.ptImageError))
                j.field("pt_image_error", r.ptImageError).field("pt_mean_ratio", r.ptMeanRatio);
            else
                j.null("pt_image_error");
            if (!r.png.empty())
                j.field("png", r.png);
            modeJson.push_back(j);
        }
        std::vector<Json> table;
        for (const PaperFps& p : kPaperTable1)
        {
            Json j;
            j.field("mode", p.mode).field("fps", p.fps).field("frame_ms", 1000.0 / p.fps);
            table.push_back(j);
        }
        Json out;
        Json gridJson;
        gridJson.field("nx", grid.nx)
            .field("ny", grid.ny)
            .field("nz", grid.nz)
            .field("extent_km",
                   std::vector<double>{gridSize.x() / 1000.0, gridSize.y() / 1000.0, gridSize.z() / 1000.0});
        const osg::Vec3d boxSize = framing.box._max - framing.box._min;
        Json viewJson;
        viewJson.field("framed", framing.framed)
            .field("box_extent_km",
                   std::vector<double>{boxSize.x() / 1000.0, boxSize.y() / 1000.0, boxSize.z() / 1000.0})
            .field("eye_km", std::vector<double>{framing.eye.x() / 1000.0, framing.eye.y() / 1000.0,
                                                 framing.eye.z() / 1000.0})
            .field("center_km", std::vector<double>{framing.center.x() / 1000.0, framing.center.y() / 1000.0,
                                                    framing.center.z() / 1000.0})
            .field("down_deg", downDeg)
            .field("fovy_deg", framing.fovyDeg)
            .field("near_m", framing.zNear)
            .field("far_m", framing.zFar);
        out.field("command", "render")
            .field("size", std::to_string(o.width) + "x" + std::to_string(o.height))
            .field("field", o.volumeFile.empty() ? std::to_string(o.nx) + "x" + std::to_string(o.ny) + "x" +
                                                       std::to_string(o.nz)
                                                 : o.volumeFile)
            .field("grid", gridJson)
            .field("view", viewJson)
            .field("frames", int(o.frames))
            .field("warmup", int(o.warmup))
            .field("reference_steps", o.referenceSteps)
            .field("visibility_km", o.visibilityKm)
            .field("detail", o.detail)
            .field("detail_scale_m", o.detailScale)
            .field("detail_strength", o.detail ? o.detailStrength : 0.0)
            .field("column_tau_change", tauChange)
            .field("edge_view", edge.framed.empty()
                                    ? Json()
                                    : Json()
                                          .field("eye_km", std::vector<double>{edge.eye.x() / 1000.0,
                                                                               edge.eye.y() / 1000.0,
                                                                               edge.eye.z() / 1000.0})
                                          .field("distance_to_edge_m", 2000.0))
            .field("renderer", harness->getGLRenderer())
            .field("render_threads", o.renderThreads)
            .field("modes", modeJson)
            .field("paper_table1", table)
            .field("paper_table1_gpu", "Intel HD Graphics (2016)")
            .field("default_speedup_vs_naive", speedup)
            .field("default_meets_5x_at_2pct",
                   def && std::isfinite(speedup) && speedup >= 5.0 && def->imageError <= 0.02)
            .field("paper_over_rtrc_frame_ms", paperOverRtrc)
            .field("default_over_octaves_frame_ms", defaultOverOctaves)
            .field("default_over_octaves_relight_ms", relightOverOctaves)
            .field("gl_errors", int(glErrors));
        if (o.sunChanges > 0)
        {
            Json s;
            s.field("light_priority", sun.priority)
                .field("light_budget_ms", sun.budgetMs)
                .field("light_budget_automatic", sun.budgetAutomatic)
                .field("software_renderer", sun.softwareRenderer)
                .field("changes", int(sun.changes))
                .field("step_deg", sun.stepDeg)
                .field("frame_ms", frameJson(sun.stats))
                .field("max_over_median", sun.maxOverMedian)
                .field("frames_over_1_5x_median", int(sun.framesOver15))
                .field("uploads", int(sun.uploads))
                .field("frame_ms_median_plain", medianOfFrames(sun, false, false))
                .field("frame_ms_median_uploading", medianOfFrames(sun, true, false))
                .field("frame_ms_median_blending", medianOfFrames(sun, false, true))
                .field("frames_over_1_5x", slowFrames(sun))
                .field("relights_started", (long long)sun.engine.started)
                .field("relights_completed", (long long)sun.engine.completed)
                .field("relights_superseded", (long long)sun.engine.superseded)
                .field("relights_cancelled", (long long)sun.engine.cancelled)
                .field("caught_up", sun.caughtUp)
                .field("catch_up_frames", int(sun.catchUpFrames))
                .field("catch_up_ms", sun.catchUpMs);
            if (sun.flickerSteps > 0)
            {
                Json f;
                f.field("steps", int(sun.flickerSteps))
                    .field("step_deg", sun.stepDeg)
                    .field("complete", sun.flickerComplete)
                    .field("frame_to_frame_rms", sun.stepChanges)
                    .field("frame_to_frame_rms_median", sun.stepChangeMedian)
                    .field("frame_to_frame_rms_max", sun.stepChangeMax)
                    .field("reseed_rms", sun.reseedChange);
                s.field("flicker", f);
            }
            out.field("sun_changes", s);
        }
        std::cout << out.str() << std::endl;
    }
    else
    {
        std::printf(
            "render %dx%d, %s: grid %dx%dx%d, %s x %s x %s km, %u frames after %u warm-up, reference %d "
            "steps, %s\n",
            o.width, o.height, o.volumeFile.empty() ? "procedural field" : o.volumeFile.c_str(), grid.nx,
            grid.ny, grid.nz, tableNumber(gridSize.x() / 1000.0, "%.3g").c_str(),
            tableNumber(gridSize.y() / 1000.0, "%.3g").c_str(),
            tableNumber(gridSize.z() / 1000.0, "%.3g").c_str(), o.frames, o.warmup, o.referenceSteps,
            harness->getGLRenderer().c_str());
        const osg::Vec3d boxSize = framing.box._max - framing.box._min;
        std::printf("view: %.1f deg down, %s km from the centre of the %s (%s x %s x %s km), planes %s to %s "
                    "km\n",
                    downDeg,
                    tableNumber((framing.box.center() - framing.eye).length() / 1000.0, "%.3g").c_str(),
                    framing.framed == "clouds" ? "clouds' box" : framing.framed.c_str(),
                    tableNumber(boxSize.x() / 1000.0, "%.3g").c_str(),
                    tableNumber(boxSize.y() / 1000.0, "%.3g").c_str(),
                    tableNumber(boxSize.z() / 1000.0, "%.3g").c_str(),
                    tableNumber(framing.zNear / 1000.0, "%.3g").c_str(),
                    tableNumber(framing.zFar / 1000.0, "%.3g").c_str());
        std::printf("%-8s %-8s %-17s %10s %10s %8s %10s %8s %9s %9s %6s   %s\n", "mode", "lighting", "phase",
                    "median ms", "p95 ms", "fps", "relight ms", "samples", "img err", "pt err", "cloud",
                    "paper fps (their GPU)");
        for (const ModeResult& r : results)
        {
            std::string paperFps = "";
            for (const PaperFps& p : kPaperTable1)
                if (r.mode.name == p.mode)
                    paperFps = Json::number(p.fps);
            std::printf("%-8s %-8s %-17s %10.1f %10.1f %8.2f %10.1f %8s %9s %9s %5.0f%%   %s\n",
                        r.mode.name.c_str(), LightModel::modeName(r.mode.lightModel.mode),
                        CloudEffects::phaseName(r.mode.effects.phase), r.stats.medianMs, r.stats.p95Ms,
                        1000.0 / r.stats.medianMs, r.relightMs,
                        tableNumber(r.samplesPerPixel, "%.1f").c_str(),
                        tableNumber(100.0 * r.imageError, "%.2f%%").c_str(),
                        tableNumber(100.0 * r.ptImageError, "%.1f%%").c_str(), 100.0 * r.cloudFraction,
                        paperFps.c_str());
        }
        // pt err is each mode on the bench's small cloud (PhysicsScene.h), whatever was drawn.
        if (o.ptPaths > 0 && !o.volumeFile.empty())
            std::printf(
                "pt err: each mode's lighting and phase on the bench's small cloud against the path tracer, "
                "not on %s\n",
                o.volumeFile.c_str());
        std::string summary;
        if (std::isfinite(speedup))
            summary += "default is " + tableNumber(speedup, "%.2f") + "x faster than naive; ";
        if (std::isfinite(paperOverRtrc))
            summary += "paper / rtrc frame time " + tableNumber(paperOverRtrc, "%.3f") + "; ";
        if (std::isfinite(defaultOverOctaves))
            summary += "default / octaves frame time " + tableNumber(defaultOverOctaves, "%.3f") +
                       ", relight " + tableNumber(relightOverOctaves, "%.3f") + "; ";
        std::printf("%s%u GL errors\n", summary.c_str(), glErrors);
        if (o.sunChanges > 0)
            std::printf(
                "sun run: %u changes of %g deg: median %.1f ms, max %.1f ms (%sx median), %u frames over "
                "1.5x; %u uploads, %llu relights completed, %llu superseded, %llu cancelled; caught up: %s "
                "after %u frames\n",
                sun.changes, sun.stepDeg, sun.stats.medianMs, sun.stats.maxMs,
                tableNumber(sun.maxOverMedian, "%.2f").c_str(), sun.framesOver15, sun.uploads,
                (unsigned long long)sun.engine.completed, (unsigned long long)sun.engine.superseded,
                (unsigned long long)sun.engine.cancelled, sun.caughtUp ? "yes" : "no", sun.catchUpFrames);
        if (sun.flickerSteps > 0)
        {
            std::printf("flicker: %zu of %u sun steps of %g deg, image change a step at most %s RMS, another "
                        "photon pattern %s\n",
                        sun.stepChanges.size(), sun.flickerSteps, sun.stepDeg,
                        tableNumber(sun.stepChangeMax, "%.4f").c_str(),
                        tableNumber(sun.reseedChange, "%.4f").c_str());
        }
    }
    return glErrors == 0 ? 0 : 1;
}

} // namespace bench
