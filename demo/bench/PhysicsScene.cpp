#include "PhysicsScene.h"

#include "BenchCommon.h"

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
const double kCameraDistance = 8000.0;
const double kCameraHeight = 150.0;

ProceduralCumulusParams sceneField(double peakExtinction)
{
    ProceduralCumulusParams p;
    p.nx = p.ny = 32;
    p.nz = 16;
    p.sizeX = p.sizeY = 4000.0;
    p.height = 2000.0;
    p.cloudBase = 400.0;
    p.cloudTop = 1700.0;
    p.coverage = 0.3;
    p.peakExtinction = peakExtinction;
    p.seed = 2;
    return p;
}

ReferenceCamera sceneCamera(int width, int height, double azimuthDeg)
{
    // Aimed at the main cloud, from kCameraDistance away horizontally at azimuthDeg (0 = +x, the
    // side the sun shines from), kCameraHeight above the ground.
    const osg::Vec3d target(-500.0, -600.0, 1050.0);
    const double a = azimuthDeg * kDeg;
    ReferenceCamera c;
    c.eye = target + osg::Vec3d(std::cos(a), std::sin(a), 0.0) * kCameraDistance;
    c.eye.z() = kCameraHeight;
    c.center = target;
    c.up = osg::Vec3d(0.0, 0.0, 1.0);
    c.fovyDeg = 18.0;
    c.width = width;
    c.height = height;
    return c;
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
TracedReference traceReference(const PhysicsScene& scene, int maxBounces, const std::string& stage)
{
    const PhysicsSceneSettings& s = scene.settings;
    PathTracerSettings pts;
    pts.paths = s.paths;
    pts.seed = s.seed;
    pts.threads = s.threads;
    pts.maxBounces = maxBounces;
    if (s.progress)
        pts.progress = [&s, stage](double f) { s.progress(stage, f); };
    TracedReference ref;
    ref.image = pathTraceImage(*scene.volume, scene.sun, scene.camera, pts);
    if (!ref.image.error.empty())
        throw std::runtime_error(ref.image.error);

    double sumSe = 0.0, sumSe2 = 0.0;
    for (std::size_t k = 0; k < scene.mask.size(); ++k)
        if (scene.mask[k])
        {
            ref.sumRadiance += ref.image.radiance[k];
            sumSe += ref.image.stdError[k];
            sumSe2 += double(ref.image.stdError[k]) * ref.image.stdError[k];
        }
    const double n = double(scene.cloudPixels);
    ref.meanRadiance = ref.sumRadiance / n;
    ref.meanRelStdError = sumSe / ref.sumRadiance;
    ref.noiseRelRmse = std::sqrt(sumSe2 / n) / ref.meanRadiance;
    ref.ratioStdError = std::sqrt(sumSe2) / ref.sumRadiance;
    return ref;
}
} // namespace

ImageError TracedReference::compare(const std::vector<float>& radiance, const std::vector<char>& mask) const
{
    const std::vector<float>& reference = image.radiance;
    double sum2 = 0.0, sumA = 0.0, sumB = 0.0;
    std::size_t n = 0;
    for (std::size_t k = 0; k < radiance.size(); ++k)
    {
        if (!mask[k])
            continue;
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
    return e;
}

double TracedReference::withoutNoise(double relRmse) const
{
    // The tracer's noise and the mode's error are independent, so their squares add; an error
    // below the noise is indistinguishable from none.
    return std::sqrt(std::max(0.0, relRmse * relRmse - noiseRelRmse * noiseRelRmse));
}

ModeImage PhysicsScene::evaluate(const LightModel& model, CloudEffects::Phase phase,
                                 const ReferenceRenderSettings* multipleScattering) const
{
    ModeImage out;
    osg::ref_ptr<const CloudVolume> drawn = applyPhase(*volume, phase);
    const auto start = std::chrono::steady_clock::now();
    LightResult light = computeLight(*drawn, sun, model);
    out.relightMs = elapsedMs(start);
    if (!light.error.empty())
        throw std::runtime_error(light.error);
    ReferenceRenderSettings view;
    view.steps = settings.steps;
    view.threads = settings.threads;
    if (multipleScattering)
    {
        view.msOctaves = multipleScattering->msOctaves;
        view.msEnergy = multipleScattering->msEnergy;
        view.msExtinction = multipleScattering->msExtinction;
        view.msAnisotropy = multipleScattering->msAnisotropy;
    }
    osg::ref_ptr<ReferenceRenderer> renderer = new ReferenceRenderer(*drawn, *light.light, view);
    out.image = renderPixelAverage(*renderer, camera, settings.supersample);
    if (!out.image.error.empty())
        throw std::runtime_error(out.image.error);
    out.renderMs = out.image.ms;
    out.vsFull = full.compare(out.image.radiance, mask);
    if (hasSingleScatterControl())
        out.vsSingleScatter = single.compare(out.image.radiance, mask);
    return out;
}

PhysicsScene makePhysicsScene(const PhysicsSceneSettings& settings)
{
    PhysicsScene scene;
    scene.settings = settings;
    scene.field = sceneField(settings.peakExtinction);
    std::string error;
    scene.volume = makeProceduralCumulus(scene.field, &error);
    if (!scene.volume)
        throw std::runtime_error(error);
    scene.sun = sunDirection(PhysicsScene::sunElevationDeg, PhysicsScene::sunAzimuthDeg);
    scene.camera = sceneCamera(settings.width, settings.height, settings.cameraAzimuthDeg);
    const ReferenceCamera& camera = scene.camera;

    // Cloud pixels, and the optical depths the scene actually has. The reach goes far past the
    // box on any ray that enters it, so each centre ray's depth is its whole depth.
    const int width = settings.width, height = settings.height;
    scene.mask.assign(std::size_t(width) * std::size_t(height), 0);
    const double reach = 4.0 * (camera.eye - camera.center).length() + 1e4;
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x)
        {
            const double tau =
                scene.volume->opticalDepth(camera.eye, camera.eye + camera.rayDirection(x, y) * reach);
            if (tau >= PhysicsScene::cloudOpticalDepth)
            {
                scene.mask[std::size_t(y) * width + x] = 1;
                scene.viewDepths.push_back(tau);
            }
        }
    scene.cloudPixels = scene.viewDepths.size();
    const VolumeGrid& grid = scene.volume->getGrid();
    const osg::BoundingBoxd box = grid.bounds();
    for (int j = 0; j < grid.ny; ++j)
        for (int i = 0; i < grid.nx; ++i)
        {
            const osg::Vec3d foot(grid.origin.x() + (i + 0.5) * grid.dx,
                                  grid.origin.y() + (j + 0.5) * grid.dy, box.zMin());
            const double tau =
                scene.volume->opticalDepth(foot, foot + osg::Vec3d(0.0, 0.0, box.zMax() - box.zMin()));
            if (tau >= PhysicsScene::cloudOpticalDepth)
                scene.columnDepths.push_back(tau);
        }
    if (scene.cloudPixels == 0)
        throw std::runtime_error("the camera sees no cloud at " + std::to_string(width) + "x" +
                                 std::to_string(height));

    scene.full = traceReference(scene, -1, "path tracing, all orders");
    if (settings.singleScatterControl)
        scene.single = traceReference(scene, 1, "path tracing, one scattering");
    return scene;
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
