// Private to the library (not installed): the cells of a VolumeGrid along each axis, and the walk
// of a ray through them in order. CloudVolume::cellAt and CloudVolume::opticalDepth, and the path
// tracer's free flight (and, through opticalDepth, its shadow rays) all use this one copy, so a
// point lookup, an optical depth and a sampled collision agree on which cell owns every point.
//
// Numerics shared by every user:
// - A boundary is always boundary(i), origin + i * spacing or origin + levels[i], and both the
//   point location and every crossing parameter compare with or divide by that same value.
// - Every crossing parameter is computed afresh from the boundary it crosses, never by adding
//   increments, so rounding does not build up over thousands of cells.
// - Cells are half-open, [boundary(i), boundary(i + 1)), the far boundary belonging to the last
//   cell (cellAt). Where a ray starts depends on its direction as well: it is in the cell it is in
//   just after its start, judged by the crossing parameters rather than by the rounded start
//   point (GridAxis::cellAlong); on an inner boundary while moving down, that is the cell below.
// - Each step of the walk moves at least one index one cell in its fixed direction, so a walk
//   ends after at most nx + ny + nz steps whatever the spacing or the rounding.
#ifndef OSGCLOUDS_CELLWALK_H
#define OSGCLOUDS_CELLWALK_H

#include <osgClouds/CloudVolume>

#include <algorithm>
#include <cstddef>
#include <limits>

namespace osgClouds
{
namespace cellwalk
{

/** The cell boundaries along one axis, in world coordinates (metres): origin + i * spacing for a
 *  uniform axis (levels null), origin + levels[i] for a levelled one. */
struct GridAxis
{
    int n = 0;
    double origin = 0.0;
    double spacing = 1.0;
    const double* levels = nullptr;

    double boundary(int i) const { return levels ? origin + levels[i] : origin + double(i) * spacing; }
    double lo() const { return boundary(0); }
    double hi() const { return boundary(n); }

    /** The cell holding v under the half-open rule, the far boundary belonging to the last cell;
     *  -1 outside [lo(), hi()] or for NaN. */
    int cellOf(double v) const
    {
        if (!(v >= lo() && v <= hi()))
            return -1;
        if (levels)
        {
            // Largest i in [0, n - 1] with boundary(i) <= v. The comparison is against
            // boundary(i) itself, not v - origin against levels[i]: the two can round apart.
            int a = 0;
            int b = n - 1;
            while (a < b)
            {
                const int mid = a + (b - a + 1) / 2;
                if (boundary(mid) <= v)
                    a = mid;
                else
                    b = mid - 1;
            }
            return a;
        }
        // The quotient is an estimate (it rounds); the comparisons against boundary() below make
        // the answer exact. The clamp comes before the cast, so no overflow.
        const double q = std::floor((v - origin) / spacing);
        int i = int(std::min(std::max(q, 0.0), double(n - 1)));
        while (i + 1 < n && v >= boundary(i + 1))
            ++i;
        while (i > 0 && v < boundary(i))
            --i;
        return i;
    }

    /** The crossing parameter of boundary(i) by the ray coordinate p + t d (d != 0). The walk
     *  computes every crossing through here, so comparisons between crossings are consistent. */
    double crossing(int i, double p, double d) const { return (boundary(i) - p) / d; }

    /** The cell the ray coordinate p + t d (d != 0) is in just after parameter t; v is that
     *  coordinate as computed (so rounded) and clamped into [lo(), hi()]. Near a boundary the
     *  rounding can put v on the wrong side; the crossing parameters, the very numbers the walk
     *  steps by, settle it. If the ray has not yet reached the boundary through which it would
     *  enter cellOf(v) (that crossing is > t), it is still in the cell before, which owns the span
     *  up to the crossing. If it has already passed the boundary it would leave by (that crossing
     *  is <= t), the walk's first span in cellOf(v) is empty and the walk steps on at once; so a
     *  start exactly on an inner boundary first spends length in the cell the ray moves into (the
     *  one below when moving down). At t = 0, v is p itself and cellOf(v) is exact: no change. */
    int cellAlong(double v, double p, double d, double t) const
    {
        int i = cellOf(v);
        if (d > 0.0)
        {
            while (i > 0 && crossing(i, p, d) > t)
                --i;
        }
        else
        {
            while (i + 1 < n && crossing(i + 1, p, d) > t)
                ++i;
        }
        return i;
    }
};

/** One cell a ray crosses: its indices, its linear index (VolumeGrid::index) and the parameter
 *  interval [t0, t1], t1 > t0, the ray spends inside it. */
struct CellSpan
{
    int i;
    int j;
    int k;
    std::size_t index;
    double t0;
    double t1;
};

/** The three axes of a grid. Holds a pointer to the grid's levels: the grid must outlive it, and
 *  must have passed VolumeGrid::validate() with at least one cell for cellOf and walk. */
struct GridAxes
{
    GridAxis axis[3];
    std::size_t nx = 0;
    std::size_t nxy = 0;

    explicit GridAxes(const VolumeGrid& grid)
    {
        axis[0] = GridAxis{grid.nx, grid.origin.x(), grid.dx, nullptr};
        axis[1] = GridAxis{grid.ny, grid.origin.y(), grid.dy, nullptr};
        axis[2] = GridAxis{grid.nz, grid.origin.z(), 0.0, grid.zLevels.data()};
        nx = std::size_t(grid.nx);
        nxy = nx * std::size_t(grid.ny);
    }

    std::size_t index(int i, int j, int k) const
    {
        return std::size_t(k) * nxy + std::size_t(j) * nx + std::size_t(i);
    }

    /** The parameter interval [t0, t1] of p + t d, t in [0, tMax], inside the grid's box (slab
     *  method); false when it is empty or a single point. An axis the ray does not move along needs
     *  no division: the ray is inside that slab or not at all. Both faces count as inside, so a
     *  ray lying in a face still meets the cells that own it. */
    bool clip(const double p[3], const double d[3], double tMax, double& t0, double& t1) const
    {
        t0 = 0.0;
        t1 = tMax;
        for (int a = 0; a < 3; ++a)
        {
            const GridAxis& ax = axis[a];
            if (d[a] == 0.0)
            {
                if (!(p[a] >= ax.lo() && p[a] <= ax.hi()))
                    return false;
                continue;
            }
            double s0 = ax.crossing(0, p[a], d[a]);
            double s1 = ax.crossing(ax.n, p[a], d[a]);
            if (s0 > s1)
                std::swap(s0, s1);
            t0 = std::max(t0, s0);
            t1 = std::min(t1, s1);
        }
        return t0 < t1;
    }

    /** Visits the cells that p + t d, t in [0, tMax], crosses with positive length, in order,
     *  calling visit(const CellSpan&) for each; visit returns false to stop the walk. Returns
     *  true when visit stopped it, false when the ray left the grid or reached tMax (or never met
     *  the grid). p and d must be finite and d non-zero; tMax may be infinite. */
    template <class Visit> bool walk(const double p[3], const double d[3], double tMax, Visit&& visit) const
    {
        if (d[0] == 0.0 && d[1] == 0.0 && d[2] == 0.0)
            return false;
        double t, tEnd;
        if (!clip(p, d, tMax, t, tEnd))
            return false;

        // The starting cell and the parameter of the next boundary on each axis. The start point
        // is clamped into the box, as rounding in p + t d may put it a hair outside.
        const double inf = std::numeric_limits<double>::infinity();
        int cell[3];
        int step[3];
        double tNext[3];
        for (int a = 0; a < 3; ++a)
        {
            const GridAxis& ax = axis[a];
            if (d[a] == 0.0)
            {
                cell[a] = ax.cellOf(std::min(std::max(p[a], ax.lo()), ax.hi()));
                step[a] = 0;
                tNext[a] = inf;
                continue;
            }
            const double v = std::min(std::max(p[a] + d[a] * t, ax.lo()), ax.hi());
            cell[a] = ax.cellAlong(v, p[a], d[a], t);
            step[a] = d[a] > 0.0 ? 1 : -1;
            tNext[a] = ax.crossing(step[a] > 0 ? cell[a] + 1 : cell[a], p[a], d[a]);
        }

        // Amanatides-Woo traversal. Axes that cross at the same parameter (an edge or a corner)
        // all step at once; the cells skipped that way are met in a single point. advance(a)
        // steps axis a if it crosses at tCross and is false once that leaves the grid; it is
        // called once per axis rather than in a loop over a, which lets cell and tNext stay in
        // registers (about 10% faster).
        double tCross = 0.0;
        auto advance = [&](int a)
        {
            if (tNext[a] != tCross)
                return true;
            const GridAxis& ax = axis[a];
            cell[a] += step[a];
            if (cell[a] < 0 || cell[a] >= ax.n)
                return false;
            tNext[a] = ax.crossing(step[a] > 0 ? cell[a] + 1 : cell[a], p[a], d[a]);
            return true;
        };
        for (;;)
        {
            tCross = std::min(tNext[0], std::min(tNext[1], tNext[2]));
            const double tExit = std::min(tCross, tEnd);
            if (tExit > t)
            {
                if (!visit(CellSpan{cell[0], cell[1], cell[2], index(cell[0], cell[1], cell[2]), t, tExit}))
                    return true;
                t = tExit;
            }
            if (!(tCross < tEnd) || !advance(0) || !advance(1) || !advance(2))
                return false;
        }
    }
};

} // namespace cellwalk
} // namespace osgClouds

#endif
