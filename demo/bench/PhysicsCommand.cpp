// osgclouds_bench physics: how far each lighting mode is from the physics, view by view. Each
// view (PhysicsScene.h: above, nadir, side, below, sun, slab; and flank, the small cloud of
// accuracy and render) is path traced once with full multiple scattering through the medium
// the view pass samples (the reference); then each mode (a CloudMode preset, evaluated as a
// CloudNode in that mode would light and draw it: physicsModeSettings) computes its light volume
// and the view pass renders it. Per view and mode: the image error against the tracer, the
// brightness and 90th-percentile ratios, the relight and render times; the slab view also the
// reflectance pi L / mu0 beside the tracer's and traceSlab's flux reflectance.
//
// The tracer's noise (tracer_noise = sqrt(mean(se^2)) / mean(pt) over the cloud pixels, se each
// pixel's standard error of the mean over its paths, PhysicsScene.h) is at most 5 % on every
// view by default: each view is traced in rounds until it is (--noise-target 0.05, at most
// --max-paths 65536 a pixel; --paths N traces N instead). The default run at 32 x 24 pixels took
// 5120 (slab) to 18432 (side) paths a pixel and ended at 4.6 to 4.8 % noise; 484 s of CPU on 2
// threads (7.5 minutes wall on this 2-core machine while other work shared it; 484 / 2 s, about
// 4 minutes, on two idle cores), the tracer nearly all of it, the view below 40 % of it. Smaller images
// cost proportionally less and leave the noise as it is.
//
// The single-scattering control, per view: the path tracer limited to one scattering
// (maxBounces 1) is the exact single-scattering image of the same medium, and the default
// preset with multiple scattering off, the volume's own phase and no octaves is the kit's
// single scattering; the one against the other is the discretisation error alone (the light
// grid, the view pass's steps, pixel sampling). What the modes lose beyond that against the full
// tracer is the light of higher orders. Seen from below a thick cloud, one scattering is next
// to nothing of the light (2e-5 of it on the default field), and the control means nothing there.
#include "BenchCommon.h"
#include "Commands.h"
#include "PhysicsScene.h"

#include <osg/Image>
#include <osgDB/WriteFile>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <iostream>
#include <limits>
#include <sstream>

namespace bench
{
using namespace osgClouds;

namespace
{
const double kPi = 3.14159265358979323846;

struct ModeRun
{
    std::string label;
    ModeImage result;
};

struct ViewRun
{
    PhysicsScene scene;
    std::vector<ModeRun> runs;
    /** The single-scattering control's mode (empty result without the control). */
    ModeRun control;
};

/** One strip: the tiles side by side (path tracer, then the modes), each zoomed; below them the
 *  signed error of each mode relative to the path tracer's mean (red brighter, blue darker, full
 *  colour at +-100 %), and under the path tracer its standard error on the same scale (grey). */
void writeStrip(const std::string& file, const PhysicsScene& scene, const std::vector<ModeRun>& runs)
{
    const ReferenceImage& pt = scene.full.image;
    const std::vector<char>& mask = scene.mask;
    const double meanPt = scene.full.meanRadiance;
    const int w = scene.camera.width, h = scene.camera.height;
    const int zoom = std::max(1, (192 + w - 1) / w);
    const int gap = 4;
    const int tiles = 1 + int(runs.size());
    const int W = tiles * w * zoom + (tiles - 1) * gap;
    const int H = 2 * h * zoom + gap;
    osg::ref_ptr<osg::Image> img = new osg::Image;
    img->allocateImage(W, H, 1, GL_RGB, GL_UNSIGNED_BYTE);
    std::fill(img->data(), img->data() + img->getTotalSizeInBytes(), (unsigned char)(40));

    // Exposure: the path tracer's 99th percentile of cloud radiance maps to white; gamma 2.2.
    std::vector<double> cloud;
    for (std::size_t k = 0; k < pt.radiance.size(); ++k)
        if (mask[k])
            cloud.push_back(pt.radiance[k]);
    const double white = std::max(quantile(cloud, 0.99), 1e-30);
    auto tone = [white](double v)
    { return (unsigned char)(255.0 * std::pow(std::min(std::max(v / white, 0.0), 1.0), 1.0 / 2.2) + 0.5); };
    // osg::Image rows count from the bottom (the png writer flips them): image row y is row
    // H - 1 - y of the osg::Image.
    auto put = [&](int tile, int band, int x, int y, unsigned char r, unsigned char g, unsigned char b)
    {
        const int x0 = tile * (w * zoom + gap) + x * zoom;
        const int y0 = band * (h * zoom + gap) + y * zoom;
        for (int j = 0; j < zoom; ++j)
            for (int i = 0; i < zoom; ++i)
            {
                unsigned char* p = img->data(x0 + i, H - 1 - (y0 + j));
                p[0] = r;
                p[1] = g;
                p[2] = b;
            }
    };
    auto diverging = [](double t, unsigned char* rgb)
    {
        t = std::min(std::max(t, -1.0), 1.0);
        const double a = std::abs(t);
        rgb[0] = (unsigned char)(255.0 * (t > 0.0 ? 1.0 : 1.0 - a) + 0.5);
        rgb[1] = (unsigned char)(255.0 * (1.0 - a) + 0.5);
        rgb[2] = (unsigned char)(255.0 * (t < 0.0 ? 1.0 : 1.0 - a) + 0.5);
    };
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
        {
            const std::size_t k = std::size_t(y) * w + x;
            const unsigned char v = tone(pt.radiance[k]);
            put(0, 0, x, y, v, v, v);
            const unsigned char s = (unsigned char)(255.0 * std::min(1.0, pt.stdError[k] / meanPt) + 0.5);
            put(0, 1, x, y, mask[k] ? s : 0, mask[k] ? s : 0, mask[k] ? s : 0);
            for (std::size_t m = 0; m < runs.size(); ++m)
            {
                const unsigned char u = tone(runs[m].result.image.radiance[k]);
                put(int(m) + 1, 0, x, y, u, u, u);
                unsigned char rgb[3] = {0, 0, 0};
                if (mask[k])
                    diverging((runs[m].result.image.radiance[k] - pt.radiance[k]) / meanPt, rgb);
                put(int(m) + 1, 1, x, y, rgb[0], rgb[1], rgb[2]);
            }
        }
    if (!osgDB::writeImageFile(*img, file))
        throw std::runtime_error("could not write " + file + " (is the osgDB png plugin installed?)");
}

std::vector<double> vec(const osg::Vec3d& v)
{
    return {v.x(), v.y(), v.z()};
}

Json depthJson(const PhysicsScene& scene)
{
    Json d;
    d.field("view_median", quantile(scene.viewDepths, 0.5))
        .field("view_p90", quantile(scene.viewDepths, 0.9));
    d.field("view_max", quantile(scene.viewDepths, 1.0));
    d.field("column_median", quantile(scene.columnDepths, 0.5))
        .field("column_max", quantile(scene.columnDepths, 1.0));
    return d;
}

/** pi L / mu0 of a mean radiance. */
double reflectance(const PhysicsScene& scene, double meanRadiance)
{
    return kPi * meanRadiance / scene.mu0;
}
} // namespace

int runPhysics(osg::ArgumentParser& args)
{
    const auto start = std::chrono::steady_clock::now();
    std::string text;
    PhysicsSceneSettings settings;
    settings.width = 32;
    settings.height = 24;
    settings.noiseTarget = 0.05;
    std::vector<PhysicsView> views = physicsSuiteViews();
    std::vector<std::string> modeNames = {"default", "paper", "rtrc", "cvvr"};
    if (readValue(args, "--views", text))
    {
        views.clear();
        for (const std::string& name : splitList(text))
        {
            PhysicsView v;
            if (!parsePhysicsView(name, v))
                throw UsageError("--views: unknown view '" + name +
                                 "' (known: above, nadir, side, below, sun, slab, flank)");
            if (std::find(views.begin(), views.end(), v) != views.end())
                throw UsageError("--views: '" + name + "' given twice");
            views.push_back(v);
        }
        if (views.empty())
            throw UsageError("--views: no view given");
    }
    if (readValue(args, "--modes", text))
    {
        modeNames = splitList(text);
        if (modeNames.empty())
            throw UsageError("--modes: no mode given");
    }
    std::vector<CloudMode> modes;
    for (const std::string& name : modeNames)
    {
        CloudMode m;
        if (!CloudMode::preset(name, m))
            throw UsageError("--modes: unknown mode '" + name +
                             "' (known: " + joined(CloudMode::presetNames()) + ")");
        for (const CloudMode& seen : modes)
            if (seen.name == name)
                throw UsageError("--modes: '" + name + "' given twice");
        modes.push_back(m);
    }
    if (readValue(args, "--size", text))
        parseSize("--size", text, settings.width, settings.height);
    if (readValue(args, "--paths", text))
    {
        settings.paths = std::uint64_t(parseInteger("--paths", text, 1, 10000000ll));
        settings.noiseTarget = 0.0;
    }
    if (readValue(args, "--noise-target", text))
    {
        if (settings.noiseTarget == 0.0)
            throw UsageError("--noise-target and --paths: one or the other (--paths is a fixed count)");
        settings.noiseTarget = parseNumber("--noise-target", text);
        if (!(settings.noiseTarget >= 0.001 && settings.noiseTarget <= 1.0))
            throw UsageError("--noise-target = " + text + " is outside [0.001, 1]");
    }
    settings.maxPaths =
        std::uint64_t(readInteger(args, "--max-paths", (long long)settings.maxPaths,
                                  (long long)PhysicsSceneSettings::kPathsPerRound, 10000000ll));
    settings.fieldSeed = std::uint32_t(readInteger(args, "--seed", settings.fieldSeed, 0, 0xffffffffll));
    settings.seed = std::uint32_t(readInteger(args, "--trace-seed", settings.seed, 0, 0xffffffffll));
    settings.supersample = int(readInteger(args, "--supersample", settings.supersample, 1, 8));
    settings.threads = int(readInteger(args, "--threads", settings.threads, 0, 1024));
    settings.peakExtinction =
        readNumber(args, "--peak-extinction", settings.peakExtinction, 1e-9, 1.0, "1/m");
    settings.albedo = readNumber(args, "--albedo", settings.albedo, 1e-9, 1.0);
    settings.sunElevationDeg = readNumber(args, "--sun-elevation", settings.sunElevationDeg, 0.1, 90.0,
                                          "degrees; the tracer's only light is the sun");
    settings.sunAzimuthDeg =
        readNumber(args, "--sun-azimuth", settings.sunAzimuthDeg, -360.0, 360.0, "degrees");
    settings.cameraAzimuthDeg = readNumber(args, "--camera-azimuth", settings.cameraAzimuthDeg, -360.0, 360.0,
                                           "degrees, the flank view");
    if (readValue(args, "--medium", text))
    {
        if (text == "trilinear")
            settings.medium = PathTracerSettings::TRILINEAR;
        else if (text == "piecewise")
            settings.medium = PathTracerSettings::PIECEWISE_CONSTANT;
        else
            throw UsageError("--medium: unknown medium '" + text + "' (known: trilinear, piecewise)");
    }
    settings.singleScatterControl = !args.read("--no-control");
    // The scattered light's price: its photons and grid for every mode that traces them.
    const long long photons = readInteger(args, "--photons", -1, 1, 1ll << 26);
    const long long photonDownsample = readInteger(args, "--photon-downsample", -1, 1, 64);
    for (CloudMode& m : modes)
        if (m.lightModel.photons > 0)
        {
            if (photons > 0)
                m.lightModel.photons = int(photons);
            if (photonDownsample > 0)
                m.lightModel.photonDownsample = int(photonDownsample);
        }
    std::string outDir;
    const bool writePng = readValue(args, "--out", outDir);
    const bool json = args.read("--json");
    rejectLeftovers(args);

    // The single-scattering control: the default preset with multiple scattering off, the
    // volume's own phase and no octaves.
    ModeSettings controlMode;
    {
        CloudMode m;
        CloudMode::preset("default", m);
        m.effects.multipleScattering = false;
        m.effects.phase = CloudEffects::PHASE_VOLUME;
        m.renderSettings.msOctaves = 0;
        controlMode = physicsModeSettings(m, settings.threads);
        controlMode.name = "single";
    }

    std::vector<ViewRun> results;
    for (PhysicsView view : views)
    {
        const std::string name = physicsViewName(view);
        PhysicsSceneSettings s = settings;
        s.view = view;
        s.progress = stageProgressPrinter("physics: " + name + ": ");
        ViewRun v;
        v.scene = makePhysicsScene(s);
        for (const CloudMode& m : modes)
        {
            std::fprintf(stderr, "physics: %s: %s\n", name.c_str(), m.name.c_str());
            ModeRun r;
            r.label = m.name;
            r.result = v.scene.evaluate(m);
            v.runs.push_back(r);
        }
        if (v.scene.hasSingleScatterControl())
        {
            v.control.label = controlMode.name;
            v.control.result = v.scene.evaluate(controlMode);
        }
        if (writePng)
        {
            std::filesystem::create_directories(outDir);
            const std::string file = (std::filesystem::path(outDir) / ("physics_" + name + ".png")).string();
            writeStrip(file, v.scene, v.runs);
            std::fprintf(
                stderr,
                "physics: wrote %s (path tracer, then %s; below: error / mean, +-100 %% full scale)\n",
                file.c_str(), joined(modeNames).c_str());
        }
        results.push_back(std::move(v));
    }
    const double wallMs =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    double maxNoise = 0.0;
    for (const ViewRun& v : results)
        maxNoise = std::max(maxNoise, v.scene.full.noiseRelRmse);
    const PhysicsScene* cloudScene = nullptr;
    for (const ViewRun& v : results)
        if (v.scene.settings.view != PhysicsView::SLAB)
        {
            cloudScene = &v.scene;
            break;
        }
    const ProceduralCumulusParams& field = results.front().scene.field;

    const std::string note =
        "Per view, over the pixels whose centre ray has optical depth >= 0.1 through the traced medium: "
        "rmse = sqrt(mean((mode - pt)^2)) / mean(pt), the path tracer's noise included; tracer_noise = "
        "sqrt(mean(se^2)) / mean(pt), se the per-pixel standard error; rmse_minus_noise removes it in "
        "quadrature; brightness_ratio = mean(mode) / mean(pt); p90_ratio = 90th percentile of mode / that of "
        "pt. The tracer traces the view pass's trilinear medium; each mode is its preset as a CloudNode "
        "applies it, without ambient or jitter. slab: reflectance = pi L / mu0 over the slab pixels. The "
        "single-scattering control holds the kit's single scattering to the tracer limited to one "
        "scattering: the discretisation error alone.";

    if (json)
    {
        Json fieldJson;
        fieldJson.field("nx", field.nx).field("ny", field.ny).field("nz", field.nz);
        fieldJson.field("size_m", std::vector<double>{field.sizeX, field.sizeY, field.height});
        fieldJson.field("cloud_base_m", field.cloudBase).field("cloud_top_m", field.cloudTop);
        fieldJson.field("coverage", field.coverage);
        if (cloudScene)
            fieldJson.field("peak_extinction_per_m", cloudScene->field.peakExtinction);
        else
            fieldJson.null("peak_extinction_per_m");
        fieldJson.field("albedo", field.albedo)
            .field("g", field.g)
            .field("field_seed", (long long)field.seed);
        Json column;
        if (cloudScene)
            column.field("median", quantile(cloudScene->columnDepths, 0.5))
                .field("max", quantile(cloudScene->columnDepths, 1.0));
        else
            column.null("median").null("max");
        fieldJson.field("column_optical_depth", column);

        Json tracer;
        tracer.field("medium", settings.medium == PathTracerSettings::TRILINEAR ? "trilinear" : "piecewise");
        if (settings.noiseTarget > 0.0)
            tracer.null("paths_per_pixel")
                .field("noise_target", settings.noiseTarget)
                .field("max_paths_per_pixel", (long long)settings.maxPaths);
        else
            tracer.field("paths_per_pixel", (long long)settings.paths).null("noise_target");
        tracer.field("seed", (long long)settings.seed).field("max_noise", maxNoise);
        Json viewPass;
        viewPass.field("supersample", settings.supersample).field("ambient", 0.0).field("jitter", false);

        std::vector<Json> viewsJson;
        for (const ViewRun& v : results)
        {
            const PhysicsScene& sc = v.scene;
            const bool slab = sc.settings.view == PhysicsView::SLAB;
            Json j;
            j.field("view", physicsViewName(sc.settings.view)).field("sees", sc.description);
            j.field("sun_elevation_deg", sc.sunElevationDeg).field("sun_azimuth_deg", sc.sunAzimuthDeg);
            Json cam;
            cam.field("eye", vec(sc.camera.eye)).field("center", vec(sc.camera.center));
            cam.field("up", vec(sc.camera.up)).field("fovy_deg", sc.camera.fovyDeg);
            cam.field("width", sc.camera.width).field("height", sc.camera.height);
            j.field("camera", cam);
            j.field("peak_extinction_per_m",
                    slab ? PhysicsScene::slabOpticalDepth / PhysicsScene::slabThickness
                         : sc.field.peakExtinction);
            j.field("cloud_pixels", (long long)sc.cloudPixels).field("optical_depth", depthJson(sc));
            j.field("tracer_noise", sc.full.noiseRelRmse);
            Json t;
            t.field("paths_per_pixel", (long long)sc.full.paths).field("ms", sc.full.image.ms);
            t.field("mean_radiance", sc.full.meanRadiance);
            t.field("p90_radiance", sc.full.p90Radiance).field("mean_rel_stderr", sc.full.meanRelStdError);
            t.field("mean_ratio_stderr", sc.full.ratioStdError);
            j.field("tracer", t);
            if (slab)
            {
                j.field("mu0", sc.mu0);
                j.field("slab_reflectance", reflectance(sc, sc.full.meanRadiance));
                j.field("slab_reflectance_stderr",
                        reflectance(sc, sc.full.meanRadiance) * sc.full.ratioStdError);
                j.field("slab_flux_reflectance", sc.slabFlux.R)
                    .field("slab_flux_reflectance_stderr", sc.slabFlux.R_se);
                j.field("slab_flux_paths", (long long)sc.slabFlux.paths);
            }
            if (sc.hasSingleScatterControl())
            {
                Json c;
                c.field("paths_per_pixel", (long long)sc.single.paths).field("ms", sc.single.image.ms);
                c.field("noise", sc.single.noiseRelRmse);
                c.field("higher_orders_share", 1.0 - sc.single.sumRadiance / sc.full.sumRadiance);
                c.field("rmse", v.control.result.vsSingleScatter.relRmse)
                    .field("rmse_minus_noise", v.control.result.vsSingleScatter.relRmseMinusNoise);
                c.field("brightness_ratio", v.control.result.vsSingleScatter.meanRatio);
                j.field("single_scatter_control", c);
            }
            else
                j.null("single_scatter_control");
            std::vector<Json> modesJson;
            for (const ModeRun& r : v.runs)
            {
                const ImageError& e = r.result.vsFull;
                Json m;
                m.field("mode", r.label)
                    .field("rmse", e.relRmse)
                    .field("rmse_minus_noise", e.relRmseMinusNoise);
                m.field("brightness_ratio", e.meanRatio).field("p90_ratio", e.p90Ratio);
                m.field("ms", r.result.relightMs + r.result.renderMs);
                m.field("relight_ms", r.result.relightMs).field("render_ms", r.result.renderMs);
                if (slab)
                    m.field("reflectance", reflectance(sc, e.meanRadiance));
                modesJson.push_back(m);
            }
            j.field("modes", modesJson);
            viewsJson.push_back(j);
        }

        Json j;
        j.field("command", "physics")
            .field("field", fieldJson)
            .field("tracer", tracer)
            .field("view_pass", viewPass);
        j.field("width", settings.width).field("height", settings.height);
        j.field("views", viewsJson).field("wall_ms", wallMs).field("note", note);
        std::cout << j.str() << std::endl;
        return 0;
    }

    std::printf("Lighting modes against path-traced multiple scattering, view by view\n");
    std::printf("  field     %d x %d x %d cells over %.0f x %.0f x %.0f m, seed %u, albedo %g", field.nx,
                field.ny, field.nz, field.sizeX, field.sizeY, field.height, field.seed, field.albedo);
    if (cloudScene)
        std::printf(", peak extinction %g 1/m; column optical depth median %.1f, max %.1f",
                    cloudScene->field.peakExtinction, quantile(cloudScene->columnDepths, 0.5),
                    quantile(cloudScene->columnDepths, 1.0));
    const std::string effort = settings.noiseTarget > 0.0
                                   ? "paths until the noise is at most " +
                                         Json::number(100.0 * settings.noiseTarget) + " % (at most " +
                                         std::to_string(settings.maxPaths) + " a pixel)"
                                   : std::to_string(settings.paths) + " paths a pixel";
    std::printf("\n  tracer    %s medium, %s, %d x %d pixels; view pass %d x %d rays a pixel, no ambient, no "
                "jitter\n",
                settings.medium == PathTracerSettings::TRILINEAR ? "trilinear" : "piecewise-constant",
                effort.c_str(), settings.width, settings.height, settings.supersample, settings.supersample);
    for (const ViewRun& v : results)
    {
        const PhysicsScene& sc = v.scene;
        const bool slab = sc.settings.view == PhysicsView::SLAB;
        std::printf("\n%s: %s; sun %.0f deg up at azimuth %.0f\n", physicsViewName(sc.settings.view),
                    sc.description.c_str(), sc.sunElevationDeg, sc.sunAzimuthDeg);
        std::printf(
            "  %zu cloud pixels, view optical depth median %.1f, p90 %.1f, max %.1f; tracer noise %.2f %% "
            "(%llu paths a pixel, %.1f s)\n",
            sc.cloudPixels, quantile(sc.viewDepths, 0.5), quantile(sc.viewDepths, 0.9),
            quantile(sc.viewDepths, 1.0), 100.0 * sc.full.noiseRelRmse, (unsigned long long)sc.full.paths,
            sc.full.image.ms / 1000.0);
        if (slab)
            std::printf("  slab reflectance pi L / mu0: tracer %.4f +- %.4f; traceSlab flux R %.4f +- %.4f\n",
                        reflectance(sc, sc.full.meanRadiance),
                        reflectance(sc, sc.full.meanRadiance) * sc.full.ratioStdError, sc.slabFlux.R,
                        sc.slabFlux.R_se);
        std::printf("  %-8s %9s %12s %11s %10s %11s %10s%s\n", "mode", "rmse", "minus noise", "brightness",
                    "p90 ratio", "relight ms", "render ms", slab ? "  reflectance" : "");
        for (const ModeRun& r : v.runs)
        {
            const ImageError& e = r.result.vsFull;
            std::printf("  %-8s %8.1f%% %11.1f%% %11.3f %10.3f %11.1f %10.1f", r.label.c_str(),
                        100.0 * e.relRmse, 100.0 * e.relRmseMinusNoise, e.meanRatio, e.p90Ratio,
                        r.result.relightMs, r.result.renderMs);
            if (slab)
                std::printf(" %12.4f", reflectance(sc, e.meanRadiance));
            std::printf("\n");
        }
        if (sc.hasSingleScatterControl())
            std::printf(
                "  single-scattering control: one scattering is %.1f %% of the light; the kit's single "
                "scattering against it: rmse %.1f %%, brightness %.3f\n",
                100.0 * sc.single.sumRadiance / sc.full.sumRadiance,
                100.0 * v.control.result.vsSingleScatter.relRmse, v.control.result.vsSingleScatter.meanRatio);
    }
    std::printf("\n  largest tracer noise %.2f %%; wall time %.1f s\n\n", 100.0 * maxNoise, wallMs / 1000.0);
    // The note, wrapped at about 100 columns.
    std::istringstream words(note);
    std::string word, line;
    while (words >> word)
    {
        if (!line.empty() && line.size() + 1 + word.size() > 100)
        {
            std::printf("  %s\n", line.c_str());
            line.clear();
        }
        line += (line.empty() ? "" : " ") + word;
    }
    if (!line.empty())
        std::printf("  %s\n", line.c_str());
    return 0;
}

} // namespace bench
