#include "PhysicsScene.h"

#include "BenchCommon.h"

#include <osgClouds/CloudNode>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/reference/ReferenceRenderer>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <memory>
#include <stdexcept>

#include <unistd.h>

namespace bench
{
using namespace osgClouds;

namespace
{
const double kDeg = M_PI / 180.0;

struct ViewName
{
    PhysicsView view;
    const char* name;
};
const ViewName kViewNames[] = {{PhysicsView::FLANK, "flank"}, {PhysicsView::ABOVE, "above"},
                               {PhysicsView::NADIR, "nadir"}, {PhysicsView::SIDE, "side"},
                               {PhysicsView::BELOW, "below"}, {PhysicsView::SUN, "sun"},
                               {PhysicsView::SLAB, "slab"}};

/** The cumulus field of every view (the slab takes its albedo and phase). */
ProceduralCumulusParams sceneField(const PhysicsSceneSettings& s)
{
    ProceduralCumulusParams p;
    p.nx = p.ny = 32;
    p.nz = 16;
    p.sizeX = p.sizeY = 4000.0;
    p.height = 2000.0;
    p.cloudBase = 400.0;
    p.cloudTop = 1700.0;
    p.coverage = 0.3;
    p.peakExtinction =
        std::isnan(s.peakExtinction) ? (s.view == PhysicsView::FLANK ? 0.02 : 0.05) : s.peakExtinction;
    if (!std::isnan(s.albedo))
        p.albedo = s.albedo;
    p.seed = s.fieldSeed;
    return p;
}

/** The slab view's medium: slabOpticalDepth over slabThickness, 40 km wide, the field's albedo
 *  and lobes with its mean weights. */
osg::ref_ptr<CloudVolume> makeSlab(const ProceduralCumulusParams& field, std::string& error)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(40, 40, 8, osg::Vec3d(-20000.0, -20000.0, 1000.0),
                                 osg::Vec3d(1000.0, 1000.0, PhysicsScene::slabThickness / 8.0));
    f.extinction.assign(f.grid.voxelCount(),
                        float(PhysicsScene::slabOpticalDepth / PhysicsScene::slabThickness));
    f.albedo.assign(1, float(field.albedo));
    f.lobes = PhaseLobes::rayleighSchlick(optics::schlickKFromG(field.g));
    f.setUniformPhaseWeights({float(field.smallParticleShare), float(1.0 - field.smallParticleShare)});
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    if (!v)
        error = "the slab: " + report.error;
    return v;
}

/** Where the main cloud is: the extinction-weighted centre of the columns within 1.2 km of the
 *  densest one, and the lowest and highest cloudy level there. */
struct MainCloud
{
    osg::Vec3d centre;
    double base = 0.0;
    double top = 0.0;
};

MainCloud findMainCloud(const CloudVolume& v)
{
    const VolumeGrid& g = v.getGrid();
    int bi = 0, bj = 0;
    double best = -1.0;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            double tau = 0.0;
            for (int k = 0; k < g.nz; ++k)
                tau += v.extinction(i, j, k) * g.dz(k);
            if (tau > best)
            {
                best = tau;
                bi = i;
                bj = j;
            }
        }
    const osg::Vec3d densest(g.origin.x() + (bi + 0.5) * g.dx, g.origin.y() + (bj + 0.5) * g.dy, 0.0);
    MainCloud c;
    double mass = 0.0;
    c.base = std::numeric_limits<double>::infinity();
    c.top = -c.base;
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                const osg::Vec3d p(g.origin.x() + (i + 0.5) * g.dx, g.origin.y() + (j + 0.5) * g.dy,
                                   g.origin.z() + 0.5 * (g.zLevels[k] + g.zLevels[k + 1]));
                const double m = v.extinction(i, j, k) * g.dz(k);
                if (!(m > 0.0) || std::hypot(p.x() - densest.x(), p.y() - densest.y()) > 1200.0)
                    continue;
                c.centre += p * m;
                mass += m;
                c.base = std::min(c.base, g.origin.z() + g.zLevels[k]);
                c.top = std::max(c.top, g.origin.z() + g.zLevels[k + 1]);
            }
    if (mass > 0.0)
        c.centre /= mass;
    else
    {
        c.centre = g.bounds().center();
        c.base = g.bounds().zMin();
        c.top = g.bounds().zMax();
    }
    return c;
}

ReferenceCamera lookAt(const osg::Vec3d& eye, const osg::Vec3d& center, const osg::Vec3d& up, double fovyDeg,
                       int width, int height)
{
    ReferenceCamera c;
    c.eye = eye;
    c.center = center;
    c.up = up;
    c.fovyDeg = fovyDeg;
    c.width = width;
    c.height = height;
    return c;
}

/** The camera, the sun and the description of each view (PhysicsScene.h). */
void placeView(PhysicsScene& scene)
{
    const PhysicsSceneSettings& s = scene.settings;
    const int w = s.width, h = s.height;
    const osg::Vec3d up(0.0, 0.0, 1.0), north(0.0, 1.0, 0.0);
    double elevation = 60.0, azimuth = 0.0;
    if (s.view == PhysicsView::FLANK)
    {
        // Aimed at the main cloud of field seed 2, 8 km away horizontally at cameraAzimuthDeg,
        // 150 m above the ground.
        const osg::Vec3d target(-500.0, -600.0, 1050.0);
        const double a = s.cameraAzimuthDeg * kDeg;
        osg::Vec3d eye = target + osg::Vec3d(std::cos(a), std::sin(a), 0.0) * 8000.0;
        eye.z() = 150.0;
        scene.camera = lookAt(eye, target, up, 18.0, w, h);
        elevation = 30.0;
        scene.description =
            "the small cloud's sunlit +x flank and shadowed -y side, from 8 km, below the base";
    }
    else if (s.view == PhysicsView::SLAB)
    {
        const osg::BoundingBoxd box = scene.volume->getGrid().bounds();
        scene.camera = lookAt(osg::Vec3d(0.0, 0.0, box.zMax() + 3000.0), osg::Vec3d(0.0, 0.0, box.zMax()),
                              north, 20.0, w, h);
        scene.description = "a homogeneous slab of optical depth 30, straight down from 3 km above it";
    }
    else
    {
        const MainCloud cloud = findMainCloud(*scene.volume);
        const osg::Vec3d& c = cloud.centre;
        switch (s.view)
        {
        case PhysicsView::ABOVE:
        {
            const double down = 40.0 * kDeg;
            scene.camera =
                lookAt(c + osg::Vec3d(std::cos(down), 0.0, std::sin(down)) * 6000.0, c, up, 24.0, w, h);
            scene.description =
                "the tops from 6 km on the sun's side, 40 degrees down, the sun behind the camera";
            break;
        }
        case PhysicsView::NADIR:
            scene.camera = lookAt(osg::Vec3d(c.x(), c.y(), 8000.0), osg::Vec3d(c.x(), c.y(), cloud.top),
                                  north, 22.0, w, h);
            scene.description = "the tops straight down from 8 km";
            break;
        case PhysicsView::SIDE:
        {
            const osg::Vec3d mid(c.x(), c.y(), 0.5 * (cloud.base + cloud.top));
            scene.camera = lookAt(mid - north * 6000.0, mid, up, 22.0, w, h);
            elevation = 30.0;
            scene.description = "level at mid height from 6 km, the sun from the right (+x)";
            break;
        }
        case PhysicsView::BELOW:
            scene.camera = lookAt(osg::Vec3d(c.x(), c.y(), scene.volume->getGrid().bounds().zMin()),
                                  osg::Vec3d(c.x(), c.y(), cloud.base), north, 80.0, w, h);
            scene.description = "the base straight up from the ground under the cloud";
            break;
        case PhysicsView::SUN:
        {
            elevation = 12.0;
            const osg::Vec3d toSun = sunDirection(elevation, azimuth);
            scene.camera = lookAt(c - toSun * 4000.0, c, up, 30.0, w, h);
            scene.description = "toward the sun behind the cloud's centre from 4 km (the silver lining)";
            break;
        }
        default:
            break;
        }
    }
    scene.sunElevationDeg = std::isnan(s.sunElevationDeg) ? elevation : s.sunElevationDeg;
    scene.sunAzimuthDeg = std::isnan(s.sunAzimuthDeg) ? azimuth : s.sunAzimuthDeg;
    scene.sun = sunDirection(scene.sunElevationDeg, scene.sunAzimuthDeg);
    scene.mu0 = scene.sun.z();
}

double elapsedMs(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

/** The view pass at supersample^2 centre rays per pixel, box-filtered: the camera of the same
 *  frustum at supersample times the resolution has its pixel centres at (x + (i + 0.5) / s). */
RenderedImage renderPixelAverage(const ReferenceRenderer& renderer, const ReferenceCamera& camera,
                                 int supersample)
{
    ReferenceCamera fine = camera;
    fine.width = camera.width * supersample;
    fine.height = camera.height * supersample;
    RenderedImage hi = renderer.render(fine);
    if (!hi.error.empty() || supersample == 1)
        return hi;
    RenderedImage out;
    out.width = camera.width;
    out.height = camera.height;
    out.ms = hi.ms;
    out.radiance.assign(std::size_t(camera.width) * camera.height, 0.0f);
    out.alpha.assign(out.radiance.size(), 0.0f);
    const double w = 1.0 / double(supersample * supersample);
    for (int y = 0; y < camera.height; ++y)
        for (int x = 0; x < camera.width; ++x)
        {
            double r = 0.0, a = 0.0;
            for (int j = 0; j < supersample; ++j)
                for (int i = 0; i < supersample; ++i)
                {
                    const std::size_t k =
                        std::size_t(y * supersample + j) * fine.width + (x * supersample + i);
                    r += hi.radiance[k];
                    a += hi.alpha[k];
                }
            out.radiance[std::size_t(y) * camera.width + x] = float(r * w);
            out.alpha[std::size_t(y) * camera.width + x] = float(a * w);
        }
    return out;
}

/** Traces one reference and sums its noise over the cloud pixels. */
/** The noise figures of ref over the scene's cloud pixels. */
void summarize(const PhysicsScene& scene, TracedReference& ref)
{
    double sumSe = 0.0, sumSe2 = 0.0;
    std::vector<double> cloud;
    ref.sumRadiance = 0.0;
    for (std::size_t k = 0; k < scene.mask.size(); ++k)
        if (scene.mask[k])
        {
            cloud.push_back(ref.image.radiance[k]);
            ref.sumRadiance += ref.image.radiance[k];
            sumSe += ref.image.stdError[k];
            sumSe2 += double(ref.image.stdError[k]) * ref.image.stdError[k];
        }
    const double n = double(scene.cloudPixels);
    ref.meanRadiance = ref.sumRadiance / n;
    ref.p90Radiance = quantile(cloud, 0.9);
    ref.meanRelStdError = sumSe / ref.sumRadiance;
    ref.noiseRelRmse = std::sqrt(sumSe2 / n) / ref.meanRadiance;
    ref.ratioStdError = std::sqrt(sumSe2) / ref.sumRadiance;
}

/** Traces one reference and sums its noise over the cloud pixels: settings.paths a pixel, or
 *  with a noise target and toTarget, rounds of fresh paths (each round its own seed) until the
 *  noise is at most the target (without toTarget, kControlPaths). A round is what the noise so far says is
 * still missing (the noise falls as one over the square root of the paths), 5 % more, in whole
 * kPathsPerRound, and never less. */
TracedReference traceReference(const PhysicsScene& scene, int maxBounces, const std::string& stage,
                               bool toTarget = true)
{
    const PhysicsSceneSettings& s = scene.settings;
    const bool adaptive = toTarget && s.noiseTarget > 0.0;
    const std::uint64_t round = PhysicsSceneSettings::kPathsPerRound;
    TracedReference ref;
    std::vector<double> sum(scene.mask.size(), 0.0), sum2(scene.mask.size(), 0.0);
    std::uint64_t paths = 0;
    std::uint64_t next = adaptive              ? std::min<std::uint64_t>(round, s.maxPaths)
                         : s.noiseTarget > 0.0 ? PhysicsSceneSettings::kControlPaths
                                               : s.paths;
    for (int r = 0; next > 0; ++r)
    {
        PathTracerSettings pts;
        pts.paths = next;
        pts.seed = s.seed + std::uint32_t(r) * 0x9e3779b9u;
        pts.threads = s.threads;
        pts.maxBounces = maxBounces;
        pts.medium = s.medium;
        if (s.progress)
        {
            const double done = double(paths), all = double(paths + next);
            const std::string name =
                adaptive ? stage + " (" + std::to_string(paths + next) + " paths a pixel)" : stage;
            pts.progress = [&s, name, done, all](double f)
            { s.progress(name, (done + f * (all - done)) / all); };
        }
        const ReferenceImage image = pathTraceImage(*scene.volume, scene.sun, scene.camera, pts);
        if (!image.error.empty())
            throw std::runtime_error(image.error);
        // The rounds pooled: each round's sums and sums of squares back from its mean and
        // standard error (var = c se^2, sum2 = (c - 1) var + c mean^2 for c paths). One round is
        // kept as it came.
        const double c = double(next);
        for (std::size_t k = 0; k < sum.size(); ++k)
        {
            const double m = image.radiance[k], se = image.stdError[k];
            sum[k] += c * m;
            sum2[k] += (c - 1.0) * c * se * se + c * m * m;
        }
        const double ms = ref.image.ms + image.ms;
        if (paths == 0)
            ref.image = image;
        paths += next;
        if (paths > next)
        {
            const double n = double(paths);
            for (std::size_t k = 0; k < sum.size(); ++k)
            {
                const double mean = sum[k] / n;
                const double var = std::max(0.0, (sum2[k] - sum[k] * mean) / (n - 1.0));
                ref.image.radiance[k] = float(mean);
                ref.image.stdError[k] = float(std::sqrt(var / n));
            }
        }
        ref.image.ms = ms;
        summarize(scene, ref);
        next = 0;
        if (adaptive && ref.noiseRelRmse > s.noiseTarget && paths < s.maxPaths)
        {
            const double ratio = ref.noiseRelRmse / s.noiseTarget;
            const double missing = 1.05 * double(paths) * (ratio * ratio - 1.0);
            next = std::max<std::uint64_t>(round, (std::uint64_t(missing) + round - 1) / round * round);
            next = std::min(next, s.maxPaths - paths);
        }
    }
    ref.paths = paths;
    return ref;
}
} // namespace

ImageError TracedReference::compare(const std::vector<float>& radiance, const std::vector<char>& mask) const
{
    const std::vector<float>& reference = image.radiance;
    double sum2 = 0.0, sumA = 0.0, sumB = 0.0;
    std::size_t n = 0;
    std::vector<double> cloud;
    for (std::size_t k = 0; k < radiance.size(); ++k)
    {
        if (!mask[k])
            continue;
        cloud.push_back(radiance[k]);
        const double d = double(radiance[k]) - double(reference[k]);
        sum2 += d * d;
        sumA += radiance[k];
        sumB += reference[k];
        ++n;
    }
    ImageError e;
    // No cloud pixel or a black reference: nothing to be relative to, the fields stay NaN.
    if (n == 0 || !(sumB > 0.0))
        return e;
    const double meanB = sumB / double(n);
    e.relRmse = std::sqrt(sum2 / double(n)) / meanB;
    e.relRmseMinusNoise = withoutNoise(e.relRmse);
    e.meanRatio = sumA / sumB;
    e.meanRadiance = sumA / double(n);
    if (p90Radiance > 0.0)
        e.p90Ratio = quantile(cloud, 0.9) / p90Radiance;
    return e;
}

double TracedReference::withoutNoise(double relRmse) const
{
    // The tracer's noise and the mode's error are independent, so their squares add; an error
    // below the noise is indistinguishable from none.
    return std::sqrt(std::max(0.0, relRmse * relRmse - noiseRelRmse * noiseRelRmse));
}

ModeSettings physicsModeSettings(const CloudMode& mode, int threads)
{
    // The node computes nothing here (no volume, no worker thread); it only applies the effects
    // to the preset's light model and view pass exactly as it does when it draws.
    osg::ref_ptr<CloudNode> node = new CloudNode;
    node->setMode(mode);
    ModeSettings m;
    m.name = mode.name;
    m.light = node->getEffectiveLightModel();
    m.light.threads = threads;
    m.phase = node->getEffects().phase;
    m.view = node->getEffectiveRenderSettings();
    m.view.ambient = 0.0;
    m.view.jitter = false;
    m.view.threads = threads;
    return m;
}

ModeImage PhysicsScene::evaluate(const ModeSettings& mode) const
{
    ModeImage out;
    osg::ref_ptr<const CloudVolume> drawn = applyPhase(*volume, mode.phase);
    const auto start = std::chrono::steady_clock::now();
    LightResult light = computeLight(*drawn, sun, mode.light);
    out.relightMs = elapsedMs(start);
    if (!light.error.empty())
        throw std::runtime_error(light.error);
    osg::ref_ptr<ReferenceRenderer> renderer = new ReferenceRenderer(*drawn, *light.light, mode.view);
    if (!renderer->valid())
        throw std::runtime_error(renderer->getError());
    out.image = renderPixelAverage(*renderer, camera, settings.supersample);
    if (!out.image.error.empty())
        throw std::runtime_error(out.image.error);
    out.renderMs = out.image.ms;
    out.vsFull = full.compare(out.image.radiance, mask);
    if (hasSingleScatterControl())
        out.vsSingleScatter = single.compare(out.image.radiance, mask);
    return out;
}

ModeImage PhysicsScene::evaluate(const CloudMode& mode) const
{
    return evaluate(physicsModeSettings(mode, settings.threads));
}

ModeImage PhysicsScene::evaluate(const LightModel& model, CloudEffects::Phase phase,
                                 const RenderSettings* multipleScattering) const
{
    ModeSettings m;
    m.name = LightModel::modeName(model.mode);
    m.light = model;
    m.phase = phase;
    m.view.steps = settings.steps;
    m.view.threads = settings.threads;
    if (multipleScattering)
    {
        m.view.msOctaves = multipleScattering->msOctaves;
        m.view.msEnergy = multipleScattering->msEnergy;
        m.view.msExtinction = multipleScattering->msExtinction;
        m.view.msAnisotropy = multipleScattering->msAnisotropy;
    }
    return evaluate(m);
}

PhysicsScene makePhysicsScene(const PhysicsSceneSettings& settings)
{
    PhysicsScene scene;
    scene.settings = settings;
    scene.field = sceneField(settings);
    std::string error;
    scene.volume = settings.view == PhysicsView::SLAB ? makeSlab(scene.field, error)
                                                      : makeProceduralCumulus(scene.field, &error);
    if (!scene.volume)
        throw std::runtime_error(error);
    placeView(scene);
    const ReferenceCamera& camera = scene.camera;
    const std::string cameraError = camera.validate();
    if (!cameraError.empty())
        throw std::runtime_error(cameraError);

    // Cloud pixels, and the optical depths the scene actually has, through the traced medium.
    // The reach goes far past the box on any ray that enters it, so each centre ray's depth is
    // its whole depth.
    const int width = settings.width, height = settings.height;
    const PathTracerSettings::Medium medium = settings.medium;
    const VolumeGrid& grid = scene.volume->getGrid();
    const osg::BoundingBoxd box = grid.bounds();
    scene.mask.assign(std::size_t(width) * std::size_t(height), 0);
    const double reach = 4.0 * ((camera.eye - box.center()).length() + box.radius()) + 1e4;
    std::vector<osg::Vec3d> from, to;
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
        {
            from.push_back(camera.eye);
            to.push_back(camera.eye + camera.rayDirection(x, y) * reach);
        }
    const std::vector<double> view = tracedOpticalDepths(*scene.volume, from, to, medium);
    for (std::size_t k = 0; k < view.size(); ++k)
        if (view[k] >= PhysicsScene::cloudOpticalDepth)
        {
            scene.mask[k] = 1;
            scene.viewDepths.push_back(view[k]);
        }
    scene.cloudPixels = scene.viewDepths.size();
    from.clear();
    to.clear();
    for (int j = 0; j < grid.ny; ++j)
        for (int i = 0; i < grid.nx; ++i)
        {
            const osg::Vec3d foot(grid.origin.x() + (i + 0.5) * grid.dx,
                                  grid.origin.y() + (j + 0.5) * grid.dy, box.zMin());
            from.push_back(foot);
            to.push_back(foot + osg::Vec3d(0.0, 0.0, box.zMax() - box.zMin()));
        }
    for (double tau : tracedOpticalDepths(*scene.volume, from, to, medium))
        if (tau >= PhysicsScene::cloudOpticalDepth)
            scene.columnDepths.push_back(tau);
    if (scene.cloudPixels == 0)
        throw std::runtime_error("the camera sees no cloud at " + std::to_string(width) + "x" +
                                 std::to_string(height));

    scene.full = traceReference(scene, -1, "path tracing, all orders");
    if (settings.singleScatterControl)
        scene.single = traceReference(scene, 1, "path tracing, one scattering", false);
    if (settings.view == PhysicsView::SLAB)
    {
        PathTracerSettings pts;
        pts.paths = PhysicsScene::slabFluxPaths;
        pts.seed = settings.seed;
        pts.threads = settings.threads;
        if (settings.progress)
            pts.progress = [&settings](double f) { settings.progress("traceSlab, flux reflectance", f); };
        const ProceduralCumulusParams& f = scene.field;
        scene.slabFlux =
            traceSlab(f.albedo, PhysicsScene::slabOpticalDepth,
                      rayleighSchlick<optics::PhaseMixture>(f.smallParticleShare, 1.0 - f.smallParticleShare,
                                                            optics::schlickKFromG(f.g)),
                      pts, scene.mu0);
        if (!scene.slabFlux.error.empty())
            throw std::runtime_error(scene.slabFlux.error);
    }
    return scene;
}

const char* physicsViewName(PhysicsView view)
{
    for (const ViewName& v : kViewNames)
        if (v.view == view)
            return v.name;
    return "unknown";
}

bool parsePhysicsView(const std::string& name, PhysicsView& view)
{
    for (const ViewName& v : kViewNames)
        if (name == v.name)
        {
            view = v.view;
            return true;
        }
    return false;
}

std::vector<PhysicsView> physicsSuiteViews()
{
    return {PhysicsView::ABOVE, PhysicsView::NADIR, PhysicsView::SIDE,
            PhysicsView::BELOW, PhysicsView::SUN,   PhysicsView::SLAB};
}

double quantile(std::vector<double> v, double q)
{
    if (v.empty())
        return std::numeric_limits<double>::quiet_NaN();
    std::sort(v.begin(), v.end());
    return v[std::min(v.size() - 1, std::size_t(q * double(v.size())))];
}

std::function<void(const std::string& stage, double fraction)> stageProgressPrinter(const std::string& prefix)
{
    const bool tty = ::isatty(::fileno(stderr)) != 0;
    const int every = tty ? 1 : 10;
    // The percent last shown, per stage: a new stage starts again from nothing.
    struct Shown
    {
        std::string stage;
        int percent = -1;
    };
    auto shown = std::make_shared<Shown>();
    return [prefix, shown, tty, every](const std::string& stage, double f)
    {
        if (stage != shown->stage)
        {
            shown->stage = stage;
            shown->percent = -1;
        }
        const int percent = int(100.0 * f) / every * every;
        if (percent == shown->percent)
            return;
        shown->percent = percent;
        std::fprintf(stderr, "%s%s%s %3d %%%s", tty ? "\r" : "", prefix.c_str(), stage.c_str(), percent,
                     !tty || percent >= 100 ? "\n" : "");
        std::fflush(stderr);
    };
}

} // namespace bench
