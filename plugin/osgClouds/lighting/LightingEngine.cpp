/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudShadows>
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>

#include "common/WorkerPool.h"
#include "lighting/LightVolumeWriter.h"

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

#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <mutex>
#include <thread>

#define LC "[osgClouds::LightingEngine] "

namespace osgClouds
{

// Everything the engine and its worker share; _mutex guards the relight's state, _paceMutex the
// pacing's (the frame budget), the atomics are read without either.
struct LightingEngine::State
{
    explicit State(const LightModel& model) : _model(model) {}

    mutable std::mutex _mutex;
    mutable std::condition_variable _wake;
    mutable std::condition_variable _idle;
    std::thread _thread;

    osg::ref_ptr<const CloudVolume> _volume;
    osg::ref_ptr<const CloudVolume> _runningVolume; // the running relight's
    bool _volumeLit = false; // a light of _volume, or of a volume of its layout, was published
    LightModel _model;
    osg::Vec3d _pendingSun;
    bool _hasPending = false;
    bool _running = false;
    bool _quit = false;
    bool _hasScheduledSun = false;
    osg::Vec3d _scheduledSun; // the sun of the newest scheduled relight
    osg::Vec3d _runningSun;
    bool _lastCancelled = false;    // the previous relight was cancelled
    bool _runningProtected = false; // the running relight follows a cancelled one
    double _thresholdCos;
    double _cancelCos;
    std::atomic<bool> _cancel{false};
    std::atomic<int> _workerPriority{PRIORITY_IDLE};
    std::atomic<int> _shadowTexels{0};
    std::atomic<int> _scatteredAveraging{kScatteredAverageLights};
    std::uint64_t _volumeSerial = 0;                // counts setVolume's changes
    std::uint64_t _lightSerial = ~std::uint64_t(0); // _volumeSerial of the volume _light was computed for
    // Pacing (frame budget): guarded by _paceMutex.
    mutable std::mutex _paceMutex;
    std::condition_variable _paceWake;
    std::condition_variable _sliceDone;
    double _budgetMs = -1.0; // negative: automatic
    bool _softwareRenderer = false;
    std::chrono::steady_clock::time_point _lastFrame = std::chrono::steady_clock::now();
    /** When the open slice opened (frame()): a slab already running then counts from here. */
    std::chrono::steady_clock::time_point _sliceStart = std::chrono::steady_clock::now();
    double _frameIntervalMs = 0.0; // between the last two frames
    double _usedMs = 0.0;
    bool _pacing = false;
    bool _sliceOpen = false;
    std::uint64_t _frames = 0;

    osg::ref_ptr<const LightVolume> _light;
    std::atomic<std::uint64_t> _generation{0};
    std::uint64_t _generationAtVolume = 0; // the generation when _volume was set
    Stats _stats;
};

LightingEngine::LightingEngine(const LightModel& model) : _s(new State(model))
{
    setThresholdDeg(0.05);
    setCancelAngleDeg(2.0);
}

void LightingEngine::setWorkerPriority(WorkerPriority priority)
{
    _s->_workerPriority.store(int(priority));
}

LightingEngine::WorkerPriority LightingEngine::getWorkerPriority() const
{
    return WorkerPriority(_s->_workerPriority.load());
}

std::uint64_t LightingEngine::getGeneration() const
{
    return _s->_generation.load(std::memory_order_acquire);
}

int LightingEngine::getScatteredAveraging() const
{
    return _s->_scatteredAveraging.load();
}

int LightingEngine::getShadowMapTexels() const
{
    return _s->_shadowTexels.load();
}

bool LightingEngine::isAutomaticLocked() const
{
    return _s->_budgetMs < 0.0;
}

void LightingEngine::startLocked()
{
    // The worker starts with the first volume: a node that never gets one costs no thread.
    if (!_s->_thread.joinable())
        _s->_thread = std::thread(&LightingEngine::run, this);
}

LightingEngine::~LightingEngine()
{
    {
        std::lock_guard<std::mutex> lock(_s->_mutex);
        _s->_quit = true;
        _s->_cancel.store(true);
        wakePacer();
    }
    _s->_wake.notify_all();
    if (_s->_thread.joinable())
        _s->_thread.join();
}

void LightingEngine::setThresholdDeg(double degrees)
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    _s->_thresholdCos = std::cos(std::max(0.0, degrees) * M_PI / 180.0);
}

void LightingEngine::setCancelAngleDeg(double degrees)
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    _s->_cancelCos = std::cos(std::max(0.0, degrees) * M_PI / 180.0);
}

std::uint64_t LightingEngine::setVolume(const CloudVolume* volume)
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    if (_s->_volume.get() == volume)
        return _s->_generationAtVolume;
    const bool sameLayout = volume && _s->_volume.valid() && volume->sameLayout(*_s->_volume);
    _s->_volumeLit = _s->_volumeLit && sameLayout;
    _s->_volume = volume;
    ++_s->_volumeSerial;
    // Lights are published under this lock, only for the volume current then (or one of its
    // layout that it replaced).
    _s->_generationAtVolume = _s->_generation.load();
    if (_s->_volume.valid())
        startLocked();
    // Weather moving on faster than a relight: the relight after a cancelled one finishes for
    // its step (its light fits, and is newer than the one drawn), as after a sun jump.
    const bool keep = _s->_runningProtected && volume && _s->_runningVolume.valid() &&
                      volume->sameLayout(*_s->_runningVolume);
    if (_s->_running && !keep)
    {
        _s->_cancel.store(true);
        wakePacer();
    }
    if (_s->_hasScheduledSun)
        scheduleLocked();
    return _s->_generationAtVolume;
}

void LightingEngine::setModel(const LightModel& model)
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    if (model == _s->_model)
        return;
    // Another light grid: what is drawn goes, so the next light is a first one.
    if (model.downsample != _s->_model.downsample)
        _s->_volumeLit = false;
    _s->_model = model;
    if (_s->_running)
    {
        _s->_cancel.store(true);
        wakePacer();
    }
    if (_s->_hasScheduledSun)
        scheduleLocked();
}

LightModel LightingEngine::getModel() const
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    return _s->_model;
}

void LightingEngine::scheduleLocked()
{
    if (_s->_hasPending)
        ++_s->_stats.superseded;
    _s->_pendingSun = _s->_scheduledSun;
    _s->_hasPending = true;
    ++_s->_stats.requested;
    _s->_wake.notify_one();
}

bool LightingEngine::requestSun(const osg::Vec3d& sunDirection)
{
    double len = sunDirection.length();
    if (!(std::isfinite(len) && len > 0.0))
        return false;
    osg::Vec3d sun = sunDirection / len;
    std::lock_guard<std::mutex> lock(_s->_mutex);
    if (_s->_hasScheduledSun && sun * _s->_scheduledSun >= _s->_thresholdCos)
        return false;
    _s->_scheduledSun = sun;
    _s->_hasScheduledSun = true;
    if (_s->_running && !_s->_runningProtected && sun * _s->_runningSun < _s->_cancelCos)
    {
        _s->_cancel.store(true);
        wakePacer();
    }
    scheduleLocked();
    return true;
}

osg::ref_ptr<const LightVolume> LightingEngine::getLight() const
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    return _s->_light;
}

bool LightingEngine::isBusy() const
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    return _s->_running || (_s->_hasPending && _s->_volume.valid());
}

bool LightingEngine::waitIdle(double timeoutMs) const
{
    std::unique_lock<std::mutex> lock(_s->_mutex);
    return _s->_idle.wait_for(lock, std::chrono::duration<double, std::milli>(timeoutMs),
                              [this] { return !_s->_running && !(_s->_hasPending && _s->_volume.valid()); });
}

LightingEngine::Stats LightingEngine::getStats() const
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    return _s->_stats;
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
        std::unique_lock<std::mutex> lock(e._s->_paceMutex);
        const auto now = std::chrono::steady_clock::now();
        if (e._s->_sliceOpen)
        {
            // Only the slab's time inside the slice: a slab that ran on its own (frames had
            // stopped) when the frame opened the slice does not spend the frame's budget before it.
            e._s->_usedMs +=
                std::chrono::duration<double, std::milli>(now - std::max(_start, e._s->_sliceStart)).count();
            if (e._s->_usedMs >= e.budgetLocked())
            {
                // The frame's slice is spent: hand the frame back.
                e._s->_sliceOpen = false;
                e._s->_sliceDone.notify_all();
            }
        }
        while (e._s->_pacing && e.budgetLocked() > 0.0 && !e._s->_sliceOpen && !e._s->_cancel.load())
        {
            if (!e.isAutomaticLocked())
            {
                e._s->_paceWake.wait(lock);
                continue;
            }
            // Automatic: frames that stopped coming leave the relight free until the next one.
            // Stopped means kPaceStallMs without one, or 4 of the last intervals between frames
            // when they were that slow already.
            const double stall = std::max(kPaceStallMs, 4.0 * e._s->_frameIntervalMs);
            const double since =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - e._s->_lastFrame)
                    .count();
            if (since >= stall)
                break;
            e._s->_paceWake.wait_for(lock, std::chrono::duration<double, std::milli>(stall - since));
        }
        _start = std::chrono::steady_clock::now();
    }

private:
    LightingEngine& _engine;
    std::chrono::steady_clock::time_point _start;
};

void LightingEngine::wakePacer()
{
    // Taking the pacer's mutex orders this after a pacer's check of _s->_cancel: it is either before
    // the check (which then sees the cancel) or the pacer is already waiting and is woken.
    {
        std::lock_guard<std::mutex> lock(_s->_paceMutex);
    }
    _s->_paceWake.notify_all();
}

void LightingEngine::setFrameBudgetMs(double ms)
{
    {
        std::lock_guard<std::mutex> lock(_s->_paceMutex);
        if (std::isfinite(ms))
            _s->_budgetMs = ms < 0.0 ? -1.0 : ms;
    }
    _s->_paceWake.notify_all();
}

double LightingEngine::budgetLocked() const
{
    if (_s->_budgetMs >= 0.0)
        return _s->_budgetMs;
    return _s->_softwareRenderer ? kSoftwareFrameBudgetMs : 0.0;
}

double LightingEngine::getFrameBudgetMs() const
{
    std::lock_guard<std::mutex> lock(_s->_paceMutex);
    return budgetLocked();
}

bool LightingEngine::isFrameBudgetAutomatic() const
{
    std::lock_guard<std::mutex> lock(_s->_paceMutex);
    return isAutomaticLocked();
}

void LightingEngine::setSoftwareRenderer(bool software)
{
    {
        std::lock_guard<std::mutex> lock(_s->_paceMutex);
        if (_s->_softwareRenderer == software)
            return;
        _s->_softwareRenderer = software;
    }
    _s->_paceWake.notify_all();
}

bool LightingEngine::getSoftwareRenderer() const
{
    std::lock_guard<std::mutex> lock(_s->_paceMutex);
    return _s->_softwareRenderer;
}

void LightingEngine::frame()
{
    std::unique_lock<std::mutex> lock(_s->_paceMutex);
    ++_s->_frames;
    const auto now = std::chrono::steady_clock::now();
    if (_s->_frames > 1)
        _s->_frameIntervalMs = std::chrono::duration<double, std::milli>(now - _s->_lastFrame).count();
    _s->_lastFrame = now;
    const double budget = budgetLocked();
    if (!_s->_pacing || !(budget > 0.0))
        return;
    // The paced relight runs now, on the worker's threads, while this frame waits: for the
    // slice's budget, or until the relight ends, or (a slab longer than the budget) at most 3x
    // the budget, after which the slab finishes alongside the frame.
    _s->_usedMs = 0.0;
    _s->_sliceStart = now;
    _s->_sliceOpen = true;
    _s->_paceWake.notify_all();
    _s->_sliceDone.wait_for(lock, std::chrono::duration<double, std::milli>(3.0 * budget),
                            [this] { return !_s->_sliceOpen || !_s->_pacing; });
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
        OSG_INFO << LC << "relight priority " << priority << " not applied: " << std::strerror(error)
                 << std::endl;
        return;
    }
#endif
    applied = priority;
}
} // namespace

void LightingEngine::setScatteredAveraging(int lights)
{
    _s->_scatteredAveraging.store(std::max(1, std::min(lights, 1024)));
}

void LightingEngine::setShadowMapTexels(int texels)
{
    std::lock_guard<std::mutex> lock(_s->_mutex);
    const int old = _s->_shadowTexels.exchange(std::max(0, std::min(texels, 8192)));
    // Shadows asked for: relight the current sun once with its table.
    if (old == 0 && _s->_shadowTexels.load() > 0 && _s->_hasScheduledSun)
        scheduleLocked();
}

void LightingEngine::run()
{
    startKitThread("osgClouds-light");
    int appliedPriority = PRIORITY_NORMAL;
    std::unique_lock<std::mutex> lock(_s->_mutex);
    for (;;)
    {
        _s->_wake.wait(lock, [this] { return _s->_quit || (_s->_hasPending && _s->_volume.valid()); });
        if (_s->_quit)
            return;
        // Take an immutable snapshot of the job; the caller may change everything meanwhile.
        osg::ref_ptr<const CloudVolume> volume = _s->_volume;
        const std::uint64_t volumeSerial = _s->_volumeSerial;
        LightModel model = _s->_model;
        osg::Vec3d sun = _s->_pendingSun;
        _s->_hasPending = false;
        _s->_running = true;
        _s->_runningSun = sun;
        _s->_runningVolume = volume;
        _s->_runningProtected = _s->_lastCancelled;
        const bool paced = _s->_volumeLit; // something of this layout is drawn already
        // The light before, when it was this volume's: its scattered light may be averaged in.
        osg::ref_ptr<const LightVolume> previous = _s->_lightSerial == volumeSerial ? _s->_light : nullptr;
        ++_s->_stats.started;
        _s->_cancel.store(false);
        lock.unlock();

        bool sliced = false;
        {
            std::lock_guard<std::mutex> pace(_s->_paceMutex);
            _s->_pacing = paced;
            _s->_usedMs = 0.0;
            sliced = paced && budgetLocked() > 0.0;
        }
        // The worker priority is for relights beside a drawn light; the first light of a volume
        // (nothing of it drawn waits for it, and at SCHED_IDLE it could starve behind a busy
        // renderer) runs at the render's. Raising the worker again may need privileges a host
        // does not have, so a lowered worker may stay lowered for it (logged at INFO).
        applyWorkerPriority(paced ? _s->_workerPriority.load() : int(PRIORITY_NORMAL), appliedPriority);
        {
            std::lock_guard<std::mutex> stats(_s->_mutex);
            _s->_stats.lastPriority = appliedPriority;
        }
        Pacer pacer(*this);
        LightResult result =
            computeLight(*volume, sun, relightModel(model, paced, sliced), &_s->_cancel, &pacer);
        {
            // The relight's sweep is over (the shadow table is not paced): a frame waiting on
            // its slice goes on.
            std::lock_guard<std::mutex> pace(_s->_paceMutex);
            _s->_pacing = false;
            _s->_sliceOpen = false;
        }
        _s->_sliceDone.notify_all();
        if (result.light && previous.valid() && result.light->hasScattered())
        {
            averageScattered(LightVolumeWriter::scattered(*result.light), sun, result.light->getModel(),
                             previous->getScattered(), previous->getSunDirection(), previous->getModel(),
                             _s->_scatteredAveraging.load(), kScatteredAverageDeg);
        }
        // The shadow table of the same sun, published with the light; a cancel drops both.
        const int shadowTexels = _s->_shadowTexels.load();
        bool shadowed = false;
        if (result.light && shadowTexels > 0 && sun.z() > 0.0)
        {
            std::string shadowError;
            osg::ref_ptr<const CloudShadowMap> map =
                computeShadowMap(*volume, sun, shadowTexels, &_s->_cancel, shadowError);
            LightVolumeWriter::setShadowMap(*result.light, map.get());
            shadowed = map.valid();
            if (!shadowed && _s->_cancel.load())
            {
                result.light = nullptr;
                result.cancelled = true;
            }
            else if (!shadowed)
                OSG_WARN << LC << shadowError << std::endl;
        }
        osg::ref_ptr<const LightVolume> replaced;
        lock.lock();
        _s->_running = false;
        _s->_runningVolume = nullptr;
        _s->_lastCancelled = result.cancelled;
        if (result.cancelled)
            ++_s->_stats.cancelled;
        else if (!result.light)
        {
            ++_s->_stats.failed;
            OSG_WARN << LC << result.error << std::endl;
        }
        else if (!(model == _s->_model))
            ++_s->_stats.cancelled; // finished for a model that has been replaced
        else if (volume == _s->_volume || (_s->_volume.valid() && volume->sameLayout(*_s->_volume)))
        {
            // Its own volume's, or the previous weather step's (the same layout: it fits what is
            // drawn, and is newer than it).
            _s->_volumeLit = true;
            LightVolumeWriter::setGeneration(*result.light, _s->_generation.load() + 1);
            replaced = _s->_light;
            _s->_light = result.light;
            _s->_lightSerial = volumeSerial;
            _s->_stats.lastMs = result.light->getComputeMs();
            ++_s->_stats.completed;
            if (shadowed)
                ++_s->_stats.shadowPasses;
            if (sun.z() < 0.0)
                ++_s->_stats.dark;
            _s->_generation.store(result.light->getGeneration(), std::memory_order_release);
        }
        else
            ++_s->_stats.cancelled; // finished for a volume that has been replaced
        _s->_idle.notify_all();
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
