// Threads for data-parallel loops: parallelFor hands out indices one at a time; a WorkerPool is a
// small fixed pool for the loops inside one computation (a relight):
// run(n, fn) calls fn(begin, end) on contiguous pieces of [0, n) across the pool and the
// calling thread, and returns when all are done. The threads live as long as the pool, so a
// loop per slab costs a wake-up, not a thread start.
#ifndef OSGCLOUDS_WORKERPOOL_H
#define OSGCLOUDS_WORKERPOOL_H

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <cstddef>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace osgClouds
{

/** What every thread the kit starts does first (Linux; nothing elsewhere): names itself (at most
 *  15 characters, "osgClouds-..."; top -H and debuggers show it) and takes every CPU the process
 *  had when the library was loaded. A thread inherits its creator's CPUs, and osgViewer pins the
 *  thread that realizes a single-threaded viewer to CPU 0 (ViewerBase::setUpThreading, "to help
 *  single threaded apps"), so without this the lighting worker and its pool, started after the
 *  viewer, all shared the render's core. A taskset or cgroup limit on the whole process is kept:
 *  it was already in force at load. */
void startKitThread(const char* name);

/** Threads for a request: requested when > 0 (at most 1024), else every hardware thread. */
int resolveThreadCount(int requested);

/** The calling thread's scheduling policy and niceness as one number (Linux; 0 elsewhere): what
 *  threads it starts inherit. */
long callerScheduling();

/** Runs worker() on `threads` threads at once, the calling thread included, and returns when all
 *  have returned. worker pulls its work from shared state (an atomic counter), so a thread that
 *  cannot be started is logged and its share is done by the others. */
void runConcurrently(int threads, const std::function<void()>& worker);

/** Runs fn(index) for every index in [0, count) on up to `threads` threads (resolveThreadCount,
 *  the calling thread included, never more than count), handing indices out one at a time from a
 *  shared counter, so that no thread idles while expensive indices are left. */
template <class Fn> void parallelFor(int threads, int count, const Fn& fn)
{
    std::atomic<int> next(0);
    auto worker = [&]()
    {
        for (int index = next.fetch_add(1); index < count; index = next.fetch_add(1))
            fn(index);
    };
    runConcurrently(std::min(resolveThreadCount(threads), std::max(count, 1)), worker);
}

class WorkerPool
{
public:
    /** threads = total threads including the caller; 0 = std::thread::hardware_concurrency(). */
    explicit WorkerPool(int threads);
    ~WorkerPool();
    WorkerPool(const WorkerPool&) = delete;
    WorkerPool& operator=(const WorkerPool&) = delete;

    int size() const { return int(_workers.size()) + 1; }

    /** Splits [0, n) into min(n, 8 size()) contiguous pieces, fixed by n and size() alone (so
     *  results that depend on the pieces do not depend on timing), and runs fn on each, the
     *  threads taking the next piece as they come free. A thread that wakes late, or shares its
     *  core, leaves its pieces to the others: with one fixed half a thread, the caller of the
     *  bench's relight waited a quarter of its working time for the other half. */
    void run(std::size_t n, const std::function<void(std::size_t, std::size_t)>& fn);

private:
    void workerLoop();
    void takePieces(const std::function<void(std::size_t, std::size_t)>& fn, std::size_t n,
                    std::size_t pieces);

    /** Pieces a run() hands out per thread. */
    static constexpr std::size_t kPiecesPerThread = 8;

    std::vector<std::thread> _workers;
    std::mutex _mutex;
    std::condition_variable _wake;
    std::condition_variable _done;
    const std::function<void(std::size_t, std::size_t)>* _job = nullptr;
    std::size_t _n = 0;
    std::size_t _pieces = 0;
    std::atomic<std::size_t> _next{0};
    std::size_t _generation = 0;
    int _pending = 0;
    bool _quit = false;
};

} // namespace osgClouds

#endif
