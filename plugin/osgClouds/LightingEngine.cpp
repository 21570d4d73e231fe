/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudShadows>
#include <osgClouds/LightingEngine>

#include "WorkerPool.h"

#include <osg/Notify>

#include <algorithm>
#include <cerrno>
#include <cstring>
#ifdef __linux__
#include <sys/resource.h>
#include <sys/syscall.h>
#include <pthread.h>
#include <sched.h>
#include <unistd.h>
#endif

#include <chrono>
#include <cmath>

#define LC "[osgClouds::LightingEngine] "

namespace osgClouds
{

LightingEngine::LightingEngine(const LightModel& model) : _model(model)
{
    setThresholdDeg(0.05);
    setCancelAngleDeg(2.0);
}

void LightingEngine::startLocked()
{
    // The worker starts with the first volume: a node that never gets one costs no thread.
    if (!_thread.joinable())
        _thread = std::thread(&LightingEngine::run, this);
}

LightingEngine::~LightingEngine()
{
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _quit = true;
        _cancel.store(true);
        wakePacer();
    }
    _wake.notify_all();
    if (_thread.joinable())
        _thread.join();
}

void LightingEngine::setThresholdDeg(double degrees)
{
    std::lock_guard<std::mutex> lock(_mutex);
    _thresholdCos = std::cos(std::max(0.0, degrees) * M_PI / 180.0);
}

void LightingEngine::setCancelAngleDeg(double degrees)
{
    std::lock_guard<std::mutex> lock(_mutex);
    _cancelCos = std::cos(std::max(0.0, degrees) * M_PI / 180.0);
}

std::uint64_t LightingEngine::setVolume(const CloudVolume* volume)
{
    std::lock_guard<std::mutex> lock(_mutex);
    if (_volume.get() == volume)
        return _generationAtVolume;
    const bool sameLayout = volume && _volume.valid() && volume->sameLayout(*_volume);
    _volumeLit = _volumeLit && sameLayout;
    _volume = volume;
    ++_volumeSerial;
    // Lights are published under this lock, only for the volume current then (or one of its
    // layout that it replaced).
    _generationAtVolume = _generation.load();
    if (_volume.valid())
        startLocked();
    // Weather moving on faster than a relight: the relight after a cancelled one finishes for
    // its step (its light fits, and is newer than the one drawn), as after a sun jump.
    const bool keep = _runningProtected && volume && _runningVolume.valid() && volume->sameLayout(*_runningVolume);
    if (_running && !keep)
    {
        _cancel.store(true);
        wakePacer();
    }
    if (_hasScheduledSun)
        scheduleLocked();
    return _generationAtVolume;
}

void LightingEngine::setModel(const LightModel& model)
{
    std::lock_guard<std::mutex> lock(_mutex);
    if (model == _model)
        return;
    // Another light grid: what is drawn goes, so the next light is a first one.
    if (model.downsample != _model.downsample)
        _volumeLit = false;
    _model = model;
    if (_running)
    {
        _cancel.store(true);
        wakePacer();
    }
    if (_hasScheduledSun)
        scheduleLocked();
}

LightModel LightingEngine::getModel() const
{
    std::lock_guard<std::mutex> lock(_mutex);
    return _model;
}

void LightingEngine::scheduleLocked()
{
    if (_hasPending)
        ++_stats.superseded;
    _pendingSun = _scheduledSun;
    _hasPending = true;
    ++_stats.requested;
    _wake.notify_one();
}

bool LightingEngine::requestSun(const osg::Vec3d& sunDirection)
{
    double len = sunDirection.length();
    if (!(std::isfinite(len) && len > 0.0))
        return false;
    osg::Vec3d sun = sunDirection / len;
    std::lock_guard<std::mutex> lock(_mutex);
    if (_hasScheduledSun && sun * _scheduledSun >= _thresholdCos)
        return false;
    _scheduledSun = sun;
    _hasScheduledSun = true;
    if (_running && !_runningProtected && sun * _runningSun < _cancelCos)
    {
        _cancel.store(true);
        wakePacer();
    }
    scheduleLocked();
    return true;
}

osg::ref_ptr<const LightVolume> LightingEngine::getLight() const
{
    std::lock_guard<std::mutex> lock(_mutex);
    return _light;
}

bool LightingEngine::isBusy() const
{
    std::lock_guard<std::mutex> lock(_mutex);
    return _running || (_hasPending && _volume.valid());
}

bool LightingEngine::waitIdle(double timeoutMs) const
{
    std::unique_lock<std::mutex> lock(_mutex);
    return _idle.wait_for(lock, std::chrono::duration<double, std::milli>(timeoutMs),
                          [this] { return !_running && !(_hasPending && _volume.valid()); });
}

LightingEngine::Stats LightingEngine::getStats() const
{
    std::lock_guard<std::mutex> lock(_mutex);
    return _stats;
}

// Between slabs: counts the worker's time against the frame's budget and, once it is spent,
// waits for the next frame (or a cancel, or the end).
class LightingEngine::Pacer : public LightPacer
{
public:
    explicit Pacer(LightingEngine& engine) : _engine(engine), _start(std::chrono::steady_clock::now()) {}
    void beforeSlab() override
    {
        LightingEngine& e = _engine;
        std::unique_lock<std::mutex> lock(e._paceMutex);
        const auto now = std::chrono::steady_clock::now();
        if (e._sliceOpen)
        {
            e._usedMs += std::chrono::duration<double, std::milli>(now - _start).count();
            if (e._usedMs >= e.budgetLocked())
            {
                // The frame's slice is spent: hand the frame back.
                e._sliceOpen = false;
                e._sliceDone.notify_all();
            }
        }
        while (e._pacing && e.budgetLocked() > 0.0 && !e._sliceOpen && !e._cancel.load())
        {
            if (!e.isAutomaticLocked())
            {
                e._paceWake.wait(lock);
                continue;
            }
            // Automatic: frames that stopped coming leave the relight free until the next one.
            // Stopped means kPaceStallMs without one, or 4 of the last intervals between frames
            // when they were that slow already.
            const double stall = std::max(kPaceStallMs, 4.0 * e._frameIntervalMs);
            const double since =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - e._lastFrame).count();
            if (since >= stall)
                break;
            e._paceWake.wait_for(lock, std::chrono::duration<double, std::milli>(stall - since));
        }
        _start = std::chrono::steady_clock::now();
    }

private:
    LightingEngine& _engine;
    std::chrono::steady_clock::time_point _start;
};

void LightingEngine::wakePacer()
{
    // Taking the pacer's mutex orders this after a pacer's check of _cancel: it is either before
    // the check (which then sees the cancel) or the pacer is already waiting and is woken.
    {
        std::lock_guard<std::mutex> lock(_paceMutex);
    }
    _paceWake.notify_all();
}

void LightingEngine::setFrameBudgetMs(double ms)
{
    {
        std::lock_guard<std::mutex> lock(_paceMutex);
        if (std::isfinite(ms))
            _budgetMs = ms < 0.0 ? -1.0 : ms;
    }
    _paceWake.notify_all();
}

double LightingEngine::budgetLocked() const
{
    if (_budgetMs >= 0.0)
        return _budgetMs;
    return _softwareRenderer ? kSoftwareFrameBudgetMs : 0.0;
}

double LightingEngine::getFrameBudgetMs() const
{
    std::lock_guard<std::mutex> lock(_paceMutex);
    return budgetLocked();
}

bool LightingEngine::isFrameBudgetAutomatic() const
{
    std::lock_guard<std::mutex> lock(_paceMutex);
    return isAutomaticLocked();
}

void LightingEngine::setSoftwareRenderer(bool software)
{
    {
        std::lock_guard<std::mutex> lock(_paceMutex);
        if (_softwareRenderer == software)
            return;
        _softwareRenderer = software;
    }
    _paceWake.notify_all();
}

bool LightingEngine::getSoftwareRenderer() const
{
    std::lock_guard<std::mutex> lock(_paceMutex);
    return _softwareRenderer;
}

void LightingEngine::frame()
{
    std::unique_lock<std::mutex> lock(_paceMutex);
    ++_frames;
    const auto now = std::chrono::steady_clock::now();
    if (_frames > 1)
        _frameIntervalMs = std::chrono::duration<double, std::milli>(now - _lastFrame).count();
    _lastFrame = now;
    const double budget = budgetLocked();
    if (!_pacing || !(budget > 0.0))
        return;
    // The paced relight runs now, on the worker's threads, while this frame waits: for the
    // slice's budget, or until the relight ends, or (a slab longer than the budget) at most 3x
    // the budget, after which the slab finishes alongside the frame.
    _usedMs = 0.0;
    _sliceOpen = true;
    _paceWake.notify_all();
    _sliceDone.wait_for(lock, std::chrono::duration<double, std::milli>(3.0 * budget),
                        [this] { return !_sliceOpen || !_pacing; });
}

namespace
{
// The model a relight runs with. Once the volume's light is drawn, "every hardware thread" leaves
// one to the render: two relight threads on two cores, even at SCHED_IDLE, took the caches and the
// memory bandwidth from a software GL's frames (the bench's sun run on the 400 x 400 x 50 field:
// 3 frames in 100 over 1.5x the median, the slowest 1.6-1.8x; with one thread none, 1.19x). The
// first light, with nothing drawn yet, takes them all. The result is the same on any number of
// threads; so does a paced relight, which computes while the frame waits for its slice.
LightModel relightModel(const LightModel& model, bool drawn, bool sliced)
{
    LightModel m = model;
    if (drawn && !sliced && m.threads == 0)
        m.threads = std::max(1, resolveThreadCount(0) - 1);
    return m;
}

// The calling thread's scheduling (Linux: per thread; the threads it starts inherit it).
void applyWorkerPriority(int priority, int& applied)
{
    if (priority == applied)
        return;
#ifdef __linux__
    sched_param param{};
    const int policy = priority == LightingEngine::PRIORITY_IDLE ? SCHED_IDLE : SCHED_OTHER;
    int error = pthread_setschedparam(pthread_self(), policy, &param);
    if (error == 0 && setpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)),
                                  priority == LightingEngine::PRIORITY_BACKGROUND ? 10 : 0) != 0)
        error = errno;
    if (error != 0)
    {
        // Raising priority again may need privileges; lowering it never does.
        OSG_INFO << LC << "relight priority " << priority << " not applied: " << std::strerror(error) << std::endl;
        return;
    }
#endif
    applied = priority;
}
} // namespace

void LightingEngine::setScatteredAveraging(int lights)
{
    _scatteredAveraging.store(std::max(1, std::min(lights, 1024)));
}

void LightingEngine::setShadowMapTexels(int texels)
{
    std::lock_guard<std::mutex> lock(_mutex);
    const int old = _shadowTexels.exchange(std::max(0, std::min(texels, 8192)));
    // Shadows asked for: relight the current sun once with its table.
    if (old == 0 && _shadowTexels.load() > 0 && _hasScheduledSun)
        scheduleLocked();
}

void LightingEngine::run()
{
    int appliedPriority = PRIORITY_NORMAL;
    std::unique_lock<std::mutex> lock(_mutex);
    for (;;)
    {
        _wake.wait(lock, [this] { return _quit || (_hasPending && _volume.valid()); });
        if (_quit)
            return;
        // Take an immutable snapshot of the job; the caller may change everything meanwhile.
        osg::ref_ptr<const CloudVolume> volume = _volume;
        const std::uint64_t volumeSerial = _volumeSerial;
        LightModel model = _model;
        osg::Vec3d sun = _pendingSun;
        _hasPending = false;
        _running = true;
        _runningSun = sun;
        _runningVolume = volume;
        _runningProtected = _lastCancelled;
        const bool paced = _volumeLit; // something of this layout is drawn already
        // The light before, when it was this volume's: its scattered light may be averaged in.
        osg::ref_ptr<const LightVolume> previous = _lightSerial == volumeSerial ? _light : nullptr;
        ++_stats.started;
        _cancel.store(false);
        lock.unlock();

        bool sliced = false;
        {
            std::lock_guard<std::mutex> pace(_paceMutex);
            _pacing = paced;
            _usedMs = 0.0;
            sliced = paced && budgetLocked() > 0.0;
        }
        // The worker priority is for relights beside a drawn light; the first light of a volume
        // (nothing of it drawn waits for it, and at SCHED_IDLE it could starve behind a busy
        // renderer) runs at the render's. Raising the worker again may need privileges a host
        // does not have, so a lowered worker may stay lowered for it (logged at INFO).
        applyWorkerPriority(paced ? _workerPriority.load() : int(PRIORITY_NORMAL), appliedPriority);
        {
            std::lock_guard<std::mutex> stats(_mutex);
            _stats.lastPriority = appliedPriority;
        }
        Pacer pacer(*this);
        LightResult result = computeLight(*volume, sun, relightModel(model, paced, sliced), &_cancel, &pacer);
        {
            // The relight's sweep is over (the shadow table is not paced): a frame waiting on
            // its slice goes on.
            std::lock_guard<std::mutex> pace(_paceMutex);
            _pacing = false;
            _sliceOpen = false;
        }
        _sliceDone.notify_all();
        if (result.light && previous.valid() && result.light->hasScattered())
        {
            ScatteredLight scattered = result.light->takeScattered();
            averageScattered(scattered, sun, result.light->getModel(), previous->getScattered(),
                             previous->getSunDirection(), previous->getModel(), _scatteredAveraging.load(),
                             kScatteredAverageDeg);
            result.light->setScattered(std::move(scattered));
        }
        // The shadow table of the same sun, published with the light; a cancel drops both.
        const int shadowTexels = _shadowTexels.load();
        bool shadowed = false;
        if (result.light && shadowTexels > 0 && sun.z() > 0.0)
        {
            std::string shadowError;
            result.light->shadowMap = computeShadowMap(*volume, sun, shadowTexels, &_cancel, shadowError);
            shadowed = result.light->shadowMap.valid();
            if (!shadowed && _cancel.load())
            {
                result.light = nullptr;
                result.cancelled = true;
            }
            else if (!shadowed)
                OSG_WARN << LC << shadowError << std::endl;
        }
        osg::ref_ptr<const LightVolume> replaced;
        lock.lock();
        _running = false;
        _runningVolume = nullptr;
        _lastCancelled = result.cancelled;
        if (result.cancelled)
            ++_stats.cancelled;
        else if (!result.light)
        {
            ++_stats.failed;
            OSG_WARN << LC << result.error << std::endl;
        }
        else if (!(model == _model))
            ++_stats.cancelled; // finished for a model that has been replaced
        else if (volume == _volume || (_volume.valid() && volume->sameLayout(*_volume)))
        {
            // Its own volume's, or the previous weather step's (the same layout: it fits what is
            // drawn, and is newer than it).
            _volumeLit = true;
            result.light->generation = _generation.load() + 1;
            replaced = _light;
            _light = result.light;
            _lightSerial = volumeSerial;
            _stats.lastMs = result.light->computeMs;
            ++_stats.completed;
            if (shadowed)
                ++_stats.shadowPasses;
            if (sun.z() < 0.0)
                ++_stats.dark;
            _generation.store(result.light->generation, std::memory_order_release);
        }
        else
            ++_stats.cancelled; // finished for a volume that has been replaced
        _idle.notify_all();
        // What the relight leaves (the light it replaced, a result not published) is freed
        // without the lock, which the update traversal takes every frame.
        lock.unlock();
        replaced = nullptr;
        previous = nullptr;
        result = LightResult();
        volume = nullptr;
        lock.lock();
    }
}

} // namespace osgClouds
