// The kit's thread pool (plugin/osgClouds/common/WorkerPool.h): every index exactly once, pieces
// fixed by the size of the job alone, and a late thread's share taken by the others.
#include "common/WorkerPool.h"

#include <gtest/gtest.h>

#include <chrono>
#include <mutex>
#include <set>
#include <thread>
#include <utility>
#include <vector>

using namespace osgClouds;

namespace
{
using Pieces = std::set<std::pair<std::size_t, std::size_t>>;

Pieces piecesOf(WorkerPool& pool, std::size_t n, std::vector<int>& seen)
{
    std::mutex mutex;
    Pieces pieces;
    seen.assign(n, 0);
    pool.run(n,
             [&](std::size_t begin, std::size_t end)
             {
                 std::lock_guard<std::mutex> lock(mutex);
                 pieces.insert({begin, end});
                 for (std::size_t i = begin; i < end; ++i)
                     ++seen[i];
             });
    return pieces;
}
} // namespace

TEST(WorkerPool, EveryIndexOnceInPiecesThatDependOnlyOnTheJob)
{
    WorkerPool pool(3);
    ASSERT_EQ(pool.size(), 3);
    for (std::size_t n : {std::size_t(1), std::size_t(2), std::size_t(5), std::size_t(24), std::size_t(1000)})
    {
        std::vector<int> seen;
        const Pieces first = piecesOf(pool, n, seen);
        EXPECT_EQ(first.size(), std::min<std::size_t>(n, n < 2 ? 1 : 24)) << n;
        for (std::size_t i = 0; i < n; ++i)
            ASSERT_EQ(seen[i], 1) << "index " << i << " of " << n;
        std::size_t next = 0;
        for (const auto& piece : first)
        {
            EXPECT_EQ(piece.first, next) << "contiguous";
            EXPECT_LT(piece.first, piece.second) << "no empty piece";
            next = piece.second;
        }
        EXPECT_EQ(next, n);
        for (int again = 0; again < 20; ++again)
            ASSERT_EQ(piecesOf(pool, n, seen), first) << "the same pieces whoever takes them";
    }
}

// With one fixed half a thread, the caller waited for a worker that woke late or shared its core;
// now the thread that is free takes the next piece.
TEST(WorkerPool, AThreadThatIsHeldUpLeavesItsShareToTheOthers)
{
    WorkerPool pool(2);
    const std::thread::id caller = std::this_thread::get_id();
    std::mutex mutex;
    int callerPieces = 0, workerPieces = 0;
    bool held = false;
    pool.run(16,
             [&](std::size_t, std::size_t)
             {
                 bool hold = false;
                 {
                     std::lock_guard<std::mutex> lock(mutex);
                     if (std::this_thread::get_id() == caller)
                     {
                         ++callerPieces;
                         hold = !held;
                         held = true;
                     }
                     else
                         ++workerPieces;
                 }
                 // The caller's first piece is held up for 2 s; every other piece takes 1 ms.
                 std::this_thread::sleep_for(std::chrono::milliseconds(hold ? 2000 : 1));
             });
    EXPECT_EQ(callerPieces + workerPieces, 16);
    EXPECT_GE(workerPieces, 12) << "the worker took what the held-up caller could not";
}

TEST(WorkerPool, ParallelForVisitsEveryIndexOnce)
{
    std::vector<std::atomic<int>> seen(777);
    parallelFor(4, int(seen.size()), [&](int i) { seen[std::size_t(i)].fetch_add(1); });
    for (std::size_t i = 0; i < seen.size(); ++i)
        ASSERT_EQ(seen[i].load(), 1) << i;
}
