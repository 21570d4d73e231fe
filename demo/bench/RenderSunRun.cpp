// osgclouds_bench render: the sun moving every frame (--sun-changes), each frame timed, then
// frames until the light of the last sun is drawn, and the flicker of a sun step (RenderShared.h).
#include "RenderShared.h"

#include <osgClouds/CloudTechnique>
#include <osgClouds/LightVolume>

#include <algorithm>
#include <cmath>

namespace bench
{
namespace renderbench
{

namespace
{
// Frames until the drawn light is whole, not fading, and the one asked for (done(light)).
template <class Wanted>
bool renderUntilLight(headless::HeadlessViewer& harness, CloudNode& node, Wanted wanted)
{
    return renderUntil(
        harness,
        [&]()
        {
            const LightVolume* l = node.getTechnique()->getLight();
            return l && wanted(*l) && !node.getTechnique()->getPendingLight() &&
                   !node.getTechnique()->isBlendingLight();
        },
        120.0);
}
} // namespace

// From the sun the run ended at, flickerSteps more sun steps, each frame drawn once its own light
// is: the image's change a step. Then the last sun with the next photon pattern: the change the
// photons' noise makes, which a step's change should stay far below.
void measureFlicker(const RenderOptions& o, headless::HeadlessViewer& harness, CloudNode& node, SunRun& s)
{
    s.flickerSteps = o.flickerSteps;
    FloatFrame previous = readFrame(harness);
    osg::Vec3d sun;
    for (unsigned int k = 1; k <= o.flickerSteps; ++k)
    {
        sun = sunDirection(o.elevationDeg, o.azimuthDeg + double(o.sunChanges + k) * o.sunStepDeg);
        node.setSunDirection(sun);
        sun.normalize();
        if (!renderUntilLight(harness, node,
                              [&](const LightVolume& l)
                              { return (l.getSunDirection() - sun).length() < 1e-12; }))
            return;
        const FloatFrame frame = readFrame(harness);
        s.stepChanges.push_back(relativeRmse(frame, previous));
        previous = frame;
    }
    if (!s.stepChanges.empty())
    {
        std::vector<double> sorted = s.stepChanges;
        std::sort(sorted.begin(), sorted.end());
        s.stepChangeMedian = sorted[sorted.size() / 2];
        s.stepChangeMax = sorted.back();
    }
    const LightModel kept = node.getLightModel();
    LightModel reseeded = kept;
    reseeded.photonSeed += 1;
    node.setLightModel(reseeded);
    const bool lit = renderUntilLight(
        harness, node, [&](const LightVolume& l) { return l.getModel().photonSeed == reseeded.photonSeed; });
    if (lit)
        s.reseedChange = relativeRmse(readFrame(harness), previous);
    node.setLightModel(kept);
    s.flickerComplete = lit;
}

SunRun runSunChanges(const RenderOptions& o, headless::HeadlessViewer& harness, CloudNode& node)
{
    SunRun s;
    s.changes = o.sunChanges;
    s.stepDeg = o.sunStepDeg;
    s.priority = o.lightPriority == LightingEngine::PRIORITY_NORMAL       ? "normal"
                 : o.lightPriority == LightingEngine::PRIORITY_BACKGROUND ? "background"
                                                                          : "idle";
    node.getLightingEngine()->setWorkerPriority(o.lightPriority);
    node.getLightingEngine()->setFrameBudgetMs(o.lightBudgetMs);
    harness.renderFrame();
    node.getLightingEngine()->waitIdle(600000.0);
    renderUntil(harness, [&]() { return node.getUploadedGeneration() > 0; });
    s.budgetMs = node.getLightingEngine()->getFrameBudgetMs();
    s.budgetAutomatic = node.getLightingEngine()->isFrameBudgetAutomatic();
    s.softwareRenderer = node.getLightingEngine()->getSoftwareRenderer();
    harness.timeFrames(o.warmup, 0);
    const LightingEngine::Stats before = node.getLightingEngine()->getStats();

    std::vector<double> ms;
    std::uint64_t lastUploaded = node.getUploadedGeneration();
    osg::Vec3d sun;
    for (unsigned int i = 1; i <= o.sunChanges; ++i)
    {
        sun = sunDirection(o.elevationDeg, o.azimuthDeg + double(i) * o.sunStepDeg);
        node.setSunDirection(sun);
        SunRun::Frame f;
        f.uploading = node.getTechnique()->getPendingLight() != nullptr;
        const LightingEngine::Stats was = node.getLightingEngine()->getStats();
        if (!harness.renderFrame())
            throw std::runtime_error("a frame of the sun run failed");
        ms.push_back(harness.getLastFrameMs());
        f.ms = ms.back();
        f.blending = node.getTechnique()->isBlendingLight();
        const LightingEngine::Stats is = node.getLightingEngine()->getStats();
        f.relightEnded =
            is.completed + is.cancelled + is.failed != was.completed + was.cancelled + was.failed;
        s.frames.push_back(f);
        if (node.getUploadedGeneration() != lastUploaded)
        {
            ++s.uploads;
            lastUploaded = node.getUploadedGeneration();
        }
    }
    s.stats = headless::summarizeFrameTimes(ms);
    s.stats.glErrors = harness.getGLErrorCount();
    s.maxOverMedian = s.stats.maxMs / s.stats.medianMs;
    for (double m : ms)
        s.framesOver15 += m > 1.5 * s.stats.medianMs ? 1u : 0u;

    // Catching up: frames until the uploaded light is the final sun's.
    sun.normalize();
    const auto start = std::chrono::steady_clock::now();
    s.caughtUp = renderUntil(
        harness,
        [&]()
        {
            ++s.catchUpFrames;
            const LightVolume* l = node.getTechnique()->getLight();
            return l && (l->getSunDirection() - sun).length() < 1e-12;
        },
        120.0);
    s.catchUpMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    if (s.caughtUp && o.flickerSteps > 0)
        measureFlicker(o, harness, node, s);
    const LightingEngine::Stats after = node.getLightingEngine()->getStats();
    s.engine.requested = after.requested - before.requested;
    s.engine.started = after.started - before.started;
    s.engine.completed = after.completed - before.completed;
    s.engine.cancelled = after.cancelled - before.cancelled;
    s.engine.superseded = after.superseded - before.superseded;
    s.engine.failed = after.failed - before.failed;
    return s;
}

// The median frame time of the sun run's frames in one state (NaN when none is).
double medianOfFrames(const SunRun& s, bool uploading, bool blending)
{
    std::vector<double> ms;
    for (const SunRun::Frame& f : s.frames)
        if (f.uploading == uploading && f.blending == blending)
            ms.push_back(f.ms);
    return headless::summarizeFrameTimes(ms).medianMs;
}

// The frames over 1.5x the run's median, each with its index (from 1) and state.
std::vector<Json> slowFrames(const SunRun& s)
{
    std::vector<Json> out;
    for (std::size_t i = 0; i < s.frames.size(); ++i)
    {
        const SunRun::Frame& f = s.frames[i];
        if (!(f.ms > 1.5 * s.stats.medianMs))
            continue;
        Json j;
        j.field("frame", int(i + 1))
            .field("ms", f.ms)
            .field("uploading", f.uploading)
            .field("blending", f.blending)
            .field("relight_ended", f.relightEnded);
        out.push_back(j);
    }
    return out;
}

} // namespace renderbench
} // namespace bench
