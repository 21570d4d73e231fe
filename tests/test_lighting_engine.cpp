// The LightingEngine: never blocks, the latest sun wins, cancellation and destruction are
// clean. Also run under ThreadSanitizer (see README).
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>
#include <osgClouds/ProceduralCumulus>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <limits>
#include <thread>
#include <cmath>

#ifdef __linux__
#include <sched.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

using namespace osgClouds;

namespace
{
osg::ref_ptr<CloudVolume> field(int n, int nz, unsigned int seed = 11)
{
    ProceduralCumulusParams p;
    p.nx = p.ny = n;
    p.nz = nz;
    p.sizeX = p.sizeY = n * 1000.0;
    p.seed = seed;
    return makeProceduralCumulus(p);
}

osg::Vec3d sunAt(double elevDeg, double azDeg)
{
    double e = elevDeg * M_PI / 180.0, a = azDeg * M_PI / 180.0;
    return osg::Vec3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
}

double msSince(std::chrono::steady_clock::time_point t)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t).count();
}

// Waits until the worker has begun n relights.
bool waitStarted(const LightingEngine& engine, std::uint64_t n)
{
    auto start = std::chrono::steady_clock::now();
    while (engine.getStats().started < n)
    {
        if (msSince(start) > 10000.0)
            return false;
        std::this_thread::yield();
    }
    return true;
}
// An engine at normal priority: at SCHED_IDLE (the default) the worker may not run at all while
// the tests beside this one (or a sanitizer's, or a busy CI machine's load) keep the cores busy,
// and the timed waits here would fail for want of a core, not of the logic they test.
osg::ref_ptr<LightingEngine> makeEngine(const LightModel& model = LightModel())
{
    osg::ref_ptr<LightingEngine> engine = new LightingEngine(model);
    EXPECT_EQ(engine->getWorkerPriority(), LightingEngine::PRIORITY_IDLE) << "the default";
    engine->setWorkerPriority(LightingEngine::PRIORITY_NORMAL);
    return engine;
}
} // namespace

TEST(LightingEngine, PublishesTheRequestedSun)
{
    osg::ref_ptr<CloudVolume> v = field(32, 10);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    EXPECT_EQ(engine->getGeneration(), 0u);
    EXPECT_FALSE(engine->getLight().valid());
    engine->setVolume(v.get());
    EXPECT_TRUE(engine->requestSun(sunAt(40, 10)));
    ASSERT_TRUE(engine->waitIdle(30000));
    ASSERT_EQ(engine->getGeneration(), 1u);
    osg::ref_ptr<const LightVolume> l = engine->getLight();
    ASSERT_TRUE(l.valid());
    EXPECT_EQ(l->getGeneration(), 1u);
    EXPECT_LT((l->getSunDirection() - sunAt(40, 10)).length(), 1e-12);
    // The published volume equals the pure function's result.
    LightResult direct = computeLight(*v, sunAt(40, 10), engine->getModel());
    EXPECT_EQ(l->getRadiance(), direct.light->getRadiance());
}

// Once a light is drawn, "every hardware thread" leaves one to the render (at least one runs);
// the first light takes them all. The light is the same on any number of threads.
TEST(LightingEngine, ARelightAfterTheFirstLeavesTheRenderACore)
{
    osg::ref_ptr<CloudVolume> v = field(32, 10);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(v.get());
    EXPECT_TRUE(engine->requestSun(sunAt(40, 10)));
    ASSERT_TRUE(engine->waitIdle(30000));
    osg::ref_ptr<const LightVolume> first = engine->getLight();
    ASSERT_TRUE(first.valid());
    EXPECT_EQ(first->getModel().threads, 0);
    EXPECT_TRUE(engine->requestSun(sunAt(45, 10)));
    ASSERT_TRUE(engine->waitIdle(30000));
    osg::ref_ptr<const LightVolume> second = engine->getLight();
    ASSERT_TRUE(second.valid());
    ASSERT_GT(second->getGeneration(), first->getGeneration());
    const int hardware = std::max(1, int(std::thread::hardware_concurrency()));
    EXPECT_GE(second->getModel().threads, 1);
    EXPECT_LE(second->getModel().threads, std::max(1, hardware - 1));
    LightResult direct = computeLight(*v, sunAt(45, 10), engine->getModel());
    EXPECT_EQ(second->getRadiance(), direct.light->getRadiance());
}

#ifdef __linux__
// osgViewer pins the thread that realizes a single-threaded viewer to CPU 0, and a thread
// inherits its creator's CPUs: the engine's worker and its pool must not share that one core.
TEST(LightingEngine, ItsThreadsRunOnEveryCpuOfTheProcessNotOnlyOnTheirCreators)
{
    cpu_set_t all;
    CPU_ZERO(&all);
    ASSERT_EQ(sched_getaffinity(0, sizeof(all), &all), 0);
    if (CPU_COUNT(&all) < 2)
        GTEST_SKIP() << "the process may use one CPU: there is nothing to widen";
    cpu_set_t one;
    CPU_ZERO(&one);
    for (int c = 0; c < CPU_SETSIZE; ++c)
        if (CPU_ISSET(c, &all))
        {
            CPU_SET(c, &one);
            break;
        }
    ASSERT_EQ(sched_setaffinity(0, sizeof(one), &one), 0) << "pinned as osgViewer pins";
    const pid_t self = pid_t(syscall(SYS_gettid));
    int widened = 0, pinned = 0;
    {
        osg::ref_ptr<CloudVolume> v = field(32, 10);
        LightModel model;
        model.threads = 2;
        osg::ref_ptr<LightingEngine> engine = makeEngine(model);
        engine->setVolume(v.get());
        EXPECT_TRUE(engine->requestSun(sunAt(40, 10)));
        ASSERT_TRUE(engine->waitIdle(30000));
        ASSERT_TRUE(engine->getLight().valid());
        // The worker and its pool's thread live on beside the idle engine; they are known by
        // their names (a sanitizer's runtime starts a thread of its own).
        for (const auto& task : std::filesystem::directory_iterator("/proc/self/task"))
        {
            const pid_t tid = pid_t(std::stol(task.path().filename().string()));
            std::ifstream commFile(task.path() / "comm");
            std::string comm;
            std::getline(commFile, comm);
            cpu_set_t mask;
            CPU_ZERO(&mask);
            if (tid == self || comm.rfind("osgClouds-", 0) != 0 ||
                sched_getaffinity(tid, sizeof(mask), &mask) != 0)
                continue;
            if (CPU_EQUAL(&mask, &all))
                ++widened;
            else
                ++pinned;
        }
    }
    EXPECT_EQ(sched_setaffinity(0, sizeof(all), &all), 0);
    EXPECT_GE(widened, 2) << "the worker and one pool thread on every CPU";
    EXPECT_EQ(pinned, 0) << "threads left on the creator's single CPU";
}
#endif

TEST(LightingEngine, RapidRequestsEndWithTheLatestSun)
{
    osg::ref_ptr<CloudVolume> v = field(48, 12);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(v.get());
    auto start = std::chrono::steady_clock::now();
    for (int i = 0; i < 200; ++i)
        engine->requestSun(sunAt(20 + 0.2 * i, 0.3 * i));
    double requestMs = msSince(start);
    ASSERT_TRUE(engine->waitIdle(60000));
    osg::ref_ptr<const LightVolume> l = engine->getLight();
    ASSERT_TRUE(l.valid());
    EXPECT_LT((l->getSunDirection() - sunAt(20 + 0.2 * 199, 0.3 * 199)).length(), 1e-12);
    LightingEngine::Stats s = engine->getStats();
    EXPECT_EQ(s.requested, 200u);
    // Most requests were dropped, far fewer relights ran than were asked for.
    EXPECT_GT(s.superseded + s.cancelled, 150u);
    EXPECT_LT(s.completed, 50u);
    EXPECT_EQ(l->getGeneration(), engine->getGeneration());
    // 200 requests took no relight's time: requestSun never waits for the worker.
    EXPECT_LT(requestMs, 1000.0);
}

TEST(LightingEngine, SmallMotionsBelowTheThresholdDoNotRelight)
{
    osg::ref_ptr<CloudVolume> v = field(16, 6);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(v.get());
    engine->setThresholdDeg(0.5);
    EXPECT_TRUE(engine->requestSun(sunAt(30, 0)));
    EXPECT_FALSE(engine->requestSun(sunAt(30, 0)));
    EXPECT_FALSE(engine->requestSun(sunAt(30.3, 0)));
    EXPECT_TRUE(engine->requestSun(sunAt(31, 0)));
    EXPECT_FALSE(engine->requestSun(osg::Vec3d(0, 0, 0)));
    EXPECT_FALSE(engine->requestSun(osg::Vec3d(std::nan(""), 0, 1)));
    ASSERT_TRUE(engine->waitIdle(30000));
    EXPECT_LT((engine->getLight()->getSunDirection() - sunAt(31, 0)).length(), 1e-12);
}

TEST(LightingEngine, AJumpCancelsTheRunningRelight)
{
    // A relight of a field large enough to take a while; a jump of 40 degrees cancels it.
    osg::ref_ptr<CloudVolume> v = field(160, 50);
    LightModel m;
    m.directions = 64;
    osg::ref_ptr<LightingEngine> engine = makeEngine(m);
    engine->setVolume(v.get());
    engine->requestSun(sunAt(10, 0));
    ASSERT_TRUE(waitStarted(*engine, 1));
    engine->requestSun(sunAt(50, 90));
    ASSERT_TRUE(engine->waitIdle(60000));
    LightingEngine::Stats s = engine->getStats();
    EXPECT_EQ(s.started, 2u);
    EXPECT_EQ(s.cancelled, 1u);
    EXPECT_EQ(s.completed, 1u);
    EXPECT_LT((engine->getLight()->getSunDirection() - sunAt(50, 90)).length(), 1e-12);
}

TEST(LightingEngine, ASunThatJumpsEveryRequestStillGetsLight)
{
    // Accelerated time: every request is a jump beyond the cancel angle, each made while a
    // relight runs. Cancelling every time would never publish; at most every other relight is
    // cancelled, and the last sun is lit in the end.
    osg::ref_ptr<CloudVolume> v = field(160, 50);
    LightModel m;
    m.directions = 64;
    osg::ref_ptr<LightingEngine> engine = makeEngine(m);
    engine->setVolume(v.get());
    for (int i = 0; i < 6; ++i)
    {
        engine->requestSun(sunAt(10 + 5 * i, 0));
        ASSERT_TRUE(waitStarted(*engine, std::uint64_t(i) + 1));
    }
    ASSERT_TRUE(engine->waitIdle(60000));
    LightingEngine::Stats s = engine->getStats();
    EXPECT_GE(s.completed, 3u);
    EXPECT_LE(s.cancelled, 3u);
    EXPECT_EQ(s.completed + s.cancelled, s.started);
    EXPECT_LT((engine->getLight()->getSunDirection() - sunAt(35, 0)).length(), 1e-12);
}

TEST(LightingEngine, ASmallMoveSupersedesWithoutCancelling)
{
    osg::ref_ptr<CloudVolume> v = field(120, 40);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(v.get());
    engine->requestSun(sunAt(30, 0));
    ASSERT_TRUE(waitStarted(*engine, 1));
    engine->requestSun(sunAt(30.5, 0)); // within the 2 degree cancel angle
    ASSERT_TRUE(engine->waitIdle(60000));
    LightingEngine::Stats s = engine->getStats();
    EXPECT_EQ(s.cancelled, 0u);
    EXPECT_EQ(s.completed, 2u); // the running relight was published, then the newer one
    EXPECT_LT((engine->getLight()->getSunDirection() - sunAt(30.5, 0)).length(), 1e-12);
}

TEST(LightingEngine, NewVolumeRelightsAndOldResultIsNotPublished)
{
    osg::ref_ptr<CloudVolume> a = field(120, 40), b = field(24, 8);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(a.get());
    engine->requestSun(sunAt(30, 0));
    engine->setVolume(b.get());
    ASSERT_TRUE(engine->waitIdle(60000));
    osg::ref_ptr<const LightVolume> l = engine->getLight();
    ASSERT_TRUE(l.valid());
    EXPECT_EQ(l->getGrid().nx, 24);
    EXPECT_EQ(l->getRadiance().size(), b->getGrid().voxelCount());
}

TEST(LightingEngine, SetVolumeNamesTheGenerationAfterWhichEveryLightIsTheNewVolumes)
{
    // Volumes so small that their relight can complete between setVolume() and a
    // getGeneration() read after it: CloudNode took that read as the new volume's start, and
    // then dropped the new volume's only light and waited for it forever (it freed the old
    // volume's copies in between; 16 of 20 runs of the 3-D texture limit test). setVolume()
    // returns it under the engine's lock: each volume's one light is exactly the next one.
    osg::ref_ptr<CloudVolume> a = field(6, 3), b = field(4, 2);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(a.get());
    engine->requestSun(sunAt(30, 0));
    ASSERT_TRUE(engine->waitIdle(30000));
    for (int i = 0; i < 200; ++i)
    {
        const CloudVolume* v = (i % 2) ? a.get() : b.get();
        const std::uint64_t before = engine->setVolume(v);
        ASSERT_TRUE(engine->waitIdle(30000));
        osg::ref_ptr<const LightVolume> light = engine->getLight();
        ASSERT_TRUE(light.valid());
        ASSERT_EQ(light->getGeneration(), before + 1) << "switch " << i;
        ASSERT_EQ(light->getGrid().nx, v->getGrid().nx) << "switch " << i;
        // The same volume again: nothing new, the same first generation.
        const std::uint64_t started = engine->getStats().started;
        EXPECT_EQ(engine->setVolume(v), before);
        ASSERT_TRUE(engine->waitIdle(30000));
        EXPECT_EQ(engine->getStats().started, started);
    }
    EXPECT_EQ(engine->setVolume(nullptr), engine->getGeneration());
}

TEST(LightingEngine, WeatherMovingOnFasterThanARelightStillGetsLight)
{
    // A new step of the same layout (weather moving on) arrives while every relight runs. The
    // relight after a cancelled one finishes for its step and is published (its light fits the
    // textures drawn and is newer than theirs), as after a sun jump; before, every one was
    // cancelled and nothing was lit until the weather stopped. Paced relights (a frame budget,
    // frames only between the steps) make "while it runs" certain: one waits for frames.
    osg::ref_ptr<CloudVolume> steps[3] = {field(48, 24, 11), field(48, 24, 12), field(48, 24, 13)};
    ASSERT_TRUE(steps[0]->sameLayout(*steps[1]));
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setFrameBudgetMs(0.01);
    engine->setVolume(steps[0].get());
    engine->requestSun(sunAt(30, 0));
    ASSERT_TRUE(engine->waitIdle(60000)); // the first light is not paced
    ASSERT_TRUE(engine->requestSun(sunAt(30, 10)));
    const int switches = 6;
    for (int i = 1; i <= switches; ++i)
    {
        ASSERT_TRUE(waitStarted(*engine, std::uint64_t(1 + i)));
        EXPECT_FALSE(engine->waitIdle(20.0)) << "relight " << 1 + i << " did not wait for frames";
        engine->setVolume(steps[i % 3].get()); // while relight 1 + i waits for frames
        // Frames until the next relight starts: this one cancelled, or finished.
        const auto start = std::chrono::steady_clock::now();
        while (engine->getStats().started < std::uint64_t(2 + i) && msSince(start) < 60000.0)
        {
            engine->frame();
            std::this_thread::sleep_for(std::chrono::milliseconds(1));
        }
    }
    const LightingEngine::Stats during = engine->getStats();
    const auto start = std::chrono::steady_clock::now();
    while (engine->isBusy() && msSince(start) < 60000.0)
    {
        engine->frame();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    const LightingEngine::Stats s = engine->getStats();
    // Every other one finishes (3 of the 6 relights the steps met), then the last step's own.
    EXPECT_EQ(during.completed, 1u + 3u) << "the moving weather got no light";
    EXPECT_EQ(s.cancelled, 3u);
    EXPECT_EQ(s.completed, 1u + 3u + 1u);
    EXPECT_EQ(engine->getLight()->getGrid().nx, 48);
}

TEST(LightingEngine, DestructionDuringARelightIsClean)
{
    osg::ref_ptr<CloudVolume> v = field(200, 50);
    for (int i = 0; i < 3; ++i)
    {
        auto start = std::chrono::steady_clock::now();
        {
            osg::ref_ptr<LightingEngine> engine = makeEngine();
            engine->setVolume(v.get());
            engine->requestSun(sunAt(25, 40));
            ASSERT_TRUE(waitStarted(*engine, 1));
        } // the destructor cancels the running relight and joins the worker
        EXPECT_LT(msSince(start), 5000.0);
    }
    EXPECT_EQ(v->referenceCount(), 1);
}

TEST(LightingEngine, TheSameModelAgainDoesNotRelight)
{
    osg::ref_ptr<CloudVolume> v = field(24, 8);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setVolume(v.get());
    engine->requestSun(sunAt(30, 0));
    ASSERT_TRUE(engine->waitIdle(30000));
    const std::uint64_t started = engine->getStats().started;
    engine->setModel(engine->getModel());
    ASSERT_TRUE(engine->waitIdle(30000));
    EXPECT_EQ(engine->getStats().started, started);
    LightModel other = engine->getModel();
    other.directions = 8;
    engine->setModel(other);
    ASSERT_TRUE(engine->waitIdle(30000));
    EXPECT_EQ(engine->getStats().started, started + 1);
    EXPECT_EQ(engine->getLight()->getModel().directions, 8);
}

TEST(LightingEngine, NoVolumeMeansNoWork)
{
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    EXPECT_TRUE(engine->requestSun(sunAt(30, 0)));
    EXPECT_FALSE(engine->isBusy());
    EXPECT_TRUE(engine->waitIdle(10));
    EXPECT_EQ(engine->getGeneration(), 0u);
}

TEST(LightingEngine, ASmallSunStepAveragesTheScatteredLightAJumpDoesNot)
{
    // The published light's scattered light is averageScattered of the relight's own and the
    // light before, for the same volume and a sun step within kScatteredAverageDeg; a jump, a
    // new volume or averaging 1 publishes the relight's own.
    osg::ref_ptr<CloudVolume> v = field(24, 8);
    LightModel model;
    model.mode = LightModel::SINGLE;
    model.photons = 4096;
    osg::ref_ptr<LightingEngine> engine = makeEngine(model);
    EXPECT_EQ(engine->getScatteredAveraging(), LightingEngine::kScatteredAverageLights);
    engine->setVolume(v.get());
    auto lightFor = [&](const osg::Vec3d& sun)
    {
        EXPECT_TRUE(engine->requestSun(sun));
        EXPECT_TRUE(engine->waitIdle(60000.0));
        return engine->getLight();
    };
    osg::ref_ptr<const LightVolume> first = lightFor(sunAt(40.0, 0.0));
    ASSERT_TRUE(first.valid() && first->hasScattered());
    EXPECT_EQ(first->getScattered().lights, 1);

    osg::ref_ptr<const LightVolume> second = lightFor(sunAt(40.0, 1.0));
    ScatteredLight expected = computeLight(*v, sunAt(40.0, 1.0), model).light->getScattered();
    const std::vector<float> own = expected.moments;
    ASSERT_TRUE(averageScattered(expected, sunAt(40.0, 1.0), model, first->getScattered(), sunAt(40.0, 0.0),
                                 model, LightingEngine::kScatteredAverageLights,
                                 LightingEngine::kScatteredAverageDeg));
    EXPECT_EQ(second->getScattered().lights, 2);
    EXPECT_EQ(second->getScattered().moments, expected.moments);
    EXPECT_NE(second->getScattered().moments, own);

    // A jump: the relight's own.
    osg::ref_ptr<const LightVolume> jumped = lightFor(sunAt(40.0, 20.0));
    EXPECT_EQ(jumped->getScattered().lights, 1);
    EXPECT_EQ(jumped->getScattered().moments,
              computeLight(*v, sunAt(40.0, 20.0), model).light->getScattered().moments);
    // Averaging off.
    engine->setScatteredAveraging(1);
    osg::ref_ptr<const LightVolume> off = lightFor(sunAt(40.0, 21.0));
    EXPECT_EQ(off->getScattered().lights, 1);
    EXPECT_EQ(off->getScattered().moments,
              computeLight(*v, sunAt(40.0, 21.0), model).light->getScattered().moments);
    // Another volume of the same layout (the weather moving on): its first light is its own.
    engine->setScatteredAveraging(4);
    osg::ref_ptr<CloudVolume> step = field(24, 8, 12);
    ASSERT_TRUE(step->sameLayout(*v));
    engine->setVolume(step.get());
    ASSERT_TRUE(engine->waitIdle(60000.0));
    EXPECT_EQ(engine->getLight()->getScattered().lights, 1);
}

TEST(LightingEngine, TheAutomaticBudgetPacesOnASoftwareRendererAndNotWhenFramesStop)
{
    osg::ref_ptr<CloudVolume> v = field(200, 50);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    EXPECT_TRUE(engine->isFrameBudgetAutomatic());
    EXPECT_EQ(engine->getFrameBudgetMs(), 0.0) << "unpaced until a software renderer is reported";
    engine->setSoftwareRenderer(true);
    EXPECT_EQ(engine->getFrameBudgetMs(), LightingEngine::kSoftwareFrameBudgetMs);
    engine->setVolume(v.get());
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 0.0)));
    ASSERT_TRUE(engine->waitIdle(60000.0)) << "the first relight is not paced";

    // Frames coming: the relight computes only inside them (one slice here, then none).
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 1.0)));
    ASSERT_TRUE(waitStarted(*engine, 2));
    // The frame waits while the relight spends its slice (the budget in force, not the setting:
    // an automatic slice once closed at the first slab, a millisecond a frame).
    const auto sliceStart = std::chrono::steady_clock::now();
    engine->frame();
    EXPECT_GE(msSince(sliceStart), 0.9 * LightingEngine::kSoftwareFrameBudgetMs);
    EXPECT_FALSE(engine->waitIdle(0.5 * LightingEngine::kPaceStallMs))
        << "a paced relight ran between frames";
    const LightingEngine::Stats waiting = engine->getStats();
    EXPECT_EQ(waiting.completed, 1u);
    // No frame for kPaceStallMs: the automatic budget lets it run on its own.
    EXPECT_TRUE(engine->waitIdle(60000.0)) << "a host that stopped drawing got no light";
    EXPECT_EQ(engine->getGeneration(), 2u);

    // An explicit budget does not run on its own; an explicit 0 is unpaced on a software GL too.
    engine->setFrameBudgetMs(5.0);
    EXPECT_FALSE(engine->isFrameBudgetAutomatic());
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 2.0)));
    ASSERT_TRUE(waitStarted(*engine, 3));
    EXPECT_FALSE(engine->waitIdle(2.0 * LightingEngine::kPaceStallMs))
        << "an explicit budget ran without frames";
    engine->setFrameBudgetMs(0.0);
    EXPECT_TRUE(engine->waitIdle(60000.0));
    EXPECT_EQ(engine->getGeneration(), 3u);
    // Not finite: ignored.
    engine->setFrameBudgetMs(std::numeric_limits<double>::quiet_NaN());
    engine->setFrameBudgetMs(std::numeric_limits<double>::infinity());
    EXPECT_EQ(engine->getFrameBudgetMs(), 0.0);
    EXPECT_FALSE(engine->isFrameBudgetAutomatic());
    // Back to automatic, on a hardware GL: unpaced.
    engine->setFrameBudgetMs(-1.0);
    engine->setSoftwareRenderer(false);
    EXPECT_TRUE(engine->isFrameBudgetAutomatic());
    EXPECT_EQ(engine->getFrameBudgetMs(), 0.0);
}

TEST(LightingEngine, TheFirstLightRunsAtTheRendersPriorityTheNextAtTheWorkers)
{
    // The worker priority (SCHED_IDLE by default) is for relights beside a drawn light; the first
    // light, which nothing drawn waits for, runs at the render's priority.
    osg::ref_ptr<CloudVolume> v = field(48, 24);
    osg::ref_ptr<LightingEngine> engine = new LightingEngine(LightModel());
    ASSERT_EQ(engine->getWorkerPriority(), LightingEngine::PRIORITY_IDLE);
    engine->setVolume(v.get());
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 0.0)));
    ASSERT_TRUE(engine->waitIdle(60000.0));
    EXPECT_EQ(engine->getStats().lastPriority, int(LightingEngine::PRIORITY_NORMAL));
    // Niceness 10 rather than SCHED_IDLE here: an idle worker may get no core beside other tests.
    engine->setWorkerPriority(LightingEngine::PRIORITY_BACKGROUND);
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 5.0)));
    ASSERT_TRUE(engine->waitIdle(60000.0));
    EXPECT_EQ(engine->getGeneration(), 2u);
    EXPECT_EQ(engine->getStats().lastPriority, int(LightingEngine::PRIORITY_BACKGROUND));
}

TEST(LightingEngine, APacedRelightGoesOnOnlyFrameByFrame)
{
    // With a frame budget, a relight after the first computes until its budget is spent and then
    // waits for frame(): without frames it does not finish; with frames it does; a cancel wakes a
    // waiting relight, and destroying the engine never hangs on one.
    osg::ref_ptr<CloudVolume> v = field(48, 24);
    osg::ref_ptr<LightingEngine> engine = makeEngine();
    engine->setFrameBudgetMs(0.01);
    engine->setVolume(v.get());
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 0.0)));
    ASSERT_TRUE(engine->waitIdle(60000.0)) << "the first relight is not paced";
    EXPECT_EQ(engine->getGeneration(), 1u);

    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 1.0)));
    EXPECT_FALSE(engine->waitIdle(300.0)) << "a paced relight finished without frames";
    EXPECT_EQ(engine->getGeneration(), 1u);
    const auto start = std::chrono::steady_clock::now();
    while (engine->isBusy() && msSince(start) < 60000.0)
    {
        engine->frame();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_FALSE(engine->isBusy());
    EXPECT_EQ(engine->getGeneration(), 2u);

    // A jump of more than 2 degrees cancels a waiting relight at once, and the next one waits.
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 2.0)));
    ASSERT_TRUE(waitStarted(*engine, 3));
    ASSERT_TRUE(engine->requestSun(sunAt(40.0, 30.0)));
    const auto cancelStart = std::chrono::steady_clock::now();
    while (engine->getStats().cancelled == 0 && msSince(cancelStart) < 10000.0)
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    EXPECT_EQ(engine->getStats().cancelled, 1u);
    // Unpaced again, the last relight finishes on its own.
    engine->setFrameBudgetMs(0.0);
    EXPECT_TRUE(engine->waitIdle(60000.0));
    EXPECT_EQ(engine->getGeneration(), 3u);

    // The first light of another grid: nothing of it is drawn, so it is not paced. The next step
    // of the same layout is (the light drawn stays meanwhile), and the first light of another
    // light grid (downsample) is not.
    osg::ref_ptr<CloudVolume> other = field(40, 20), step = field(40, 20, 12);
    engine->setFrameBudgetMs(0.01);
    engine->setVolume(other.get());
    EXPECT_TRUE(engine->waitIdle(60000.0)) << "the first light of a new grid waited for frames";
    EXPECT_EQ(engine->getGeneration(), 4u);
    engine->setVolume(step.get());
    EXPECT_FALSE(engine->waitIdle(300.0)) << "the next weather step finished without frames";
    const auto stepStart = std::chrono::steady_clock::now();
    while (engine->isBusy() && msSince(stepStart) < 60000.0)
    {
        engine->frame();
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
    EXPECT_EQ(engine->getGeneration(), 5u);
    LightModel coarser = engine->getModel();
    coarser.downsample = 2;
    engine->setModel(coarser);
    EXPECT_TRUE(engine->waitIdle(60000.0)) << "the first light of a new light grid waited for frames";
    EXPECT_EQ(engine->getGeneration(), 6u);

    // Destruction while a paced relight waits.
    engine->setFrameBudgetMs(0.01);
    ASSERT_TRUE(engine->requestSun(sunAt(45.0, 60.0)));
    ASSERT_TRUE(waitStarted(*engine, 8));
    engine = nullptr; // joins the worker: must not hang
    SUCCEED();
}
