#include "common/WorkerPool.h"

#ifdef __linux__
#include <cerrno>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/syscall.h>
#include <unistd.h>
#endif

#include <osg/Notify>

#include <algorithm>
#include <system_error>

namespace osgClouds
{

namespace
{
#ifdef __linux__
// The CPUs of the thread that loaded the library, taken before any viewer is realized.
struct ProcessCpus
{
    cpu_set_t set;
    bool known = false;
    ProcessCpus()
    {
        CPU_ZERO(&set);
        known = sched_getaffinity(0, sizeof(set), &set) == 0;
    }
};
const ProcessCpus processCpus;
#endif
} // namespace

void startKitThread(const char* name)
{
#ifdef __linux__
    pthread_setname_np(pthread_self(), name);
    if (!processCpus.known)
        return;
    cpu_set_t mine;
    CPU_ZERO(&mine);
    if (sched_getaffinity(0, sizeof(mine), &mine) != 0 || CPU_EQUAL(&mine, &processCpus.set))
        return;
    if (sched_setaffinity(0, sizeof(processCpus.set), &processCpus.set) != 0)
        OSG_INFO << "[osgClouds] a worker thread keeps its creator's " << CPU_COUNT(&mine)
                 << " CPUs: the process's " << CPU_COUNT(&processCpus.set) << " were refused" << std::endl;
#endif
}

int resolveThreadCount(int requested)
{
    if (requested > 0)
        return std::min(requested, 1024);
    const unsigned hw = std::thread::hardware_concurrency();
    return hw > 0 ? int(std::min(hw, 1024u)) : 1;
}

long callerScheduling()
{
#ifdef __linux__
    errno = 0;
    const int nice = getpriority(PRIO_PROCESS, static_cast<id_t>(syscall(SYS_gettid)));
    return long(sched_getscheduler(0)) * 100 + long(nice + 40);
#else
    return 0;
#endif
}

void runConcurrently(int threads, const std::function<void()>& worker)
{
    std::vector<std::thread> pool;
    for (int t = 1; t < threads; ++t)
    {
        try
        {
            pool.emplace_back(
                [&worker]()
                {
                    startKitThread("osgClouds-par");
                    worker();
                });
        }
        catch (const std::system_error& e)
        {
            OSG_WARN << "[osgClouds] started " << pool.size() + 1 << " of " << threads
                     << " threads: " << e.what() << std::endl;
            break;
        }
    }
    worker();
    for (std::thread& t : pool)
        t.join();
}

WorkerPool::WorkerPool(int threads)
{
    const int total = resolveThreadCount(threads);
    for (int i = 1; i < total; ++i)
    {
        try
        {
            _workers.emplace_back(&WorkerPool::workerLoop, this);
        }
        catch (const std::system_error& e)
        {
            // Fewer threads change only the chunking of run(), which callers keep result-neutral.
            OSG_WARN << "[osgClouds] started " << _workers.size() + 1 << " of " << total
                     << " threads: " << e.what() << std::endl;
            break;
        }
    }
}

WorkerPool::~WorkerPool()
{
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _quit = true;
    }
    _wake.notify_all();
    for (std::thread& t : _workers)
        t.join();
}

namespace
{
void chunk(std::size_t n, std::size_t parts, std::size_t index, std::size_t& begin, std::size_t& end)
{
    begin = n * index / parts;
    end = n * (index + 1) / parts;
}
} // namespace

void WorkerPool::run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn)
{
    if (_workers.empty() || n < 2)
    {
        fn(0, n);
        return;
    }
    const std::size_t pieces = std::min(n, std::size_t(size()) * kPiecesPerThread);
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _job = &fn;
        _n = n;
        _pieces = pieces;
        _next.store(0, std::memory_order_relaxed);
        _pending = int(_workers.size());
        ++_generation;
    }
    _wake.notify_all();
    takePieces(fn, n, pieces);
    std::unique_lock<std::mutex> lock(_mutex);
    _done.wait(lock, [this] { return _pending == 0; });
    _job = nullptr;
}

void WorkerPool::takePieces(const std::function<void(std::size_t, std::size_t)>& fn, std::size_t n,
                            std::size_t pieces)
{
    for (std::size_t p = _next.fetch_add(1, std::memory_order_relaxed); p < pieces;
         p = _next.fetch_add(1, std::memory_order_relaxed))
    {
        std::size_t begin, end;
        chunk(n, pieces, p, begin, end);
        fn(begin, end);
    }
}

void WorkerPool::workerLoop()
{
    startKitThread("osgClouds-pool");
    std::size_t seen = 0;
    for (;;)
    {
        const std::function<void(std::size_t, std::size_t)>* job;
        std::size_t n, pieces;
        {
            std::unique_lock<std::mutex> lock(_mutex);
            _wake.wait(lock, [&] { return _quit || _generation != seen; });
            if (_quit)
                return;
            seen = _generation;
            job = _job;
            n = _n;
            pieces = _pieces;
        }
        takePieces(*job, n, pieces);
        {
            std::lock_guard<std::mutex> lock(_mutex);
            if (--_pending == 0)
                _done.notify_one();
        }
    }
}

} // namespace osgClouds
