/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The OpenVDB parse of the OpenVDB reader, run in its own process (osgclouds_vdb_reader) and by
// the fuzz target: VdbGrid.h.
#include "VdbGrid.h"

// OpenVDB's grid registry and its casts rely on its templates' type information being shared with
// the library: instantiated here under hidden visibility they are not, and initialize() crashes
// (or the file reads as empty). Its headers keep default visibility.
#pragma GCC visibility push(default)
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#pragma GCC visibility pop

#include <algorithm>
#include <cmath>
#include <exception>
#include <fstream>

namespace osgClouds
{

namespace
{
bool isAxisAlignedScale(const openvdb::math::Transform& transform)
{
    using namespace openvdb::math;
    const MapBase::ConstPtr map = transform.baseMap();
    return map->isType<UniformScaleMap>() || map->isType<UniformScaleTranslateMap>() ||
           map->isType<ScaleMap>() || map->isType<ScaleTranslateMap>() || map->isType<TranslationMap>();
}

std::string readGrid(const VdbGridRequest& request, VdbGrid& out, const std::string& where)
{
    VdbReport& report = out.report;
    openvdb::initialize();
    // Read as a stream: io::File reads a truncated file without a word (the missing values become
    // zeros). The stream throws at the first read past the end (caught below as a truncation):
    // OpenVDB would otherwise go on building the nodes a corrupt child mask names from a failed
    // stream (2 GB for a 26 kB file, found by fuzz_vdb), so what it allocates stays bounded by
    // what the file holds.
    std::ifstream in(request.path, std::ios::binary);
    if (!in)
        return where + "cannot open";
    in.exceptions(std::ios::failbit | std::ios::badbit);
    openvdb::io::Stream stream(in, false);
    const openvdb::GridPtrVecPtr grids = stream.getGrids();
    if (!grids)
        return where + "truncated: the file ends before its grids do";
    // The grid: the one named, else "density", else the only float grid.
    std::string name = request.grid;
    std::vector<std::string> floatGrids;
    for (const openvdb::GridBase::Ptr& g : *grids)
        if (g && g->isType<openvdb::FloatGrid>())
            floatGrids.push_back(g->getName());
    if (name.empty())
    {
        if (std::find(floatGrids.begin(), floatGrids.end(), "density") != floatGrids.end())
            name = "density";
        else if (floatGrids.size() == 1)
            name = floatGrids.front();
        else
            return where + (floatGrids.empty() ? "no float grid in the file"
                                               : "several float grids and none named density; name one");
    }
    openvdb::FloatGrid::Ptr grid;
    bool named = false;
    for (const openvdb::GridBase::Ptr& g : *grids)
        if (g && g->getName() == name)
        {
            named = true;
            if (!grid)
                grid = openvdb::gridPtrCast<openvdb::FloatGrid>(g);
        }
    if (!grid)
        return where + (named ? "grid " + name + " is not a float grid" : "no grid named " + name);
    report.gridName = name;

    const openvdb::math::Transform& transform = grid->transform();
    const openvdb::Vec3d voxel = transform.voxelSize();
    if (!isAxisAlignedScale(transform) || std::fabs(voxel.x() - voxel.y()) > 1e-6 * voxel.x() ||
        std::fabs(voxel.x() - voxel.z()) > 1e-6 * voxel.x() || !(voxel.x() > 0.0))
        return where + "grid " + name + "'s transform (" + transform.mapType() +
               ") is not a uniform axis-aligned scale; only cubic voxels are read";
    report.voxelSize = voxel.x();
    report.activeVoxels = grid->activeVoxelCount();
    if (report.activeVoxels == 0)
        return where + "grid " + name + " has no active voxels";
    const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
    for (int a = 0; a < 3; ++a)
    {
        report.indexMin[a] = box.min()[a];
        report.indexMax[a] = box.max()[a];
    }
    // Index extents in the file's axes, then the volume's (x, y, z) with z up.
    const std::uint64_t ext[3] = {std::uint64_t(std::int64_t(box.max()[0]) - box.min()[0]) + 1u,
                                  std::uint64_t(std::int64_t(box.max()[1]) - box.min()[1]) + 1u,
                                  std::uint64_t(std::int64_t(box.max()[2]) - box.min()[2]) + 1u};
    const bool yUp = request.up == 'y';
    const int n = request.downsample;
    const std::uint64_t fx = ext[0], fy = yUp ? ext[2] : ext[1], fz = yUp ? ext[1] : ext[2];
    const std::string budgetError = checkVdbGridBudget(where + "grid " + name, fx, fy, fz, n, request.budget);
    if (!budgetError.empty())
        return budgetError;
    out.nx = int((fx + n - 1) / n);
    out.ny = int((fy + n - 1) / n);
    out.nz = int((fz + n - 1) / n);
    out.density.assign(std::size_t(out.nx) * std::size_t(out.ny) * std::size_t(out.nz), 0.0f);
    // Adds density v over the file's index box [lo, hi] (a voxel, or an active tile).
    auto add = [&](const openvdb::Coord& lo, const openvdb::Coord& hi, float v)
    {
        if (!std::isfinite(v))
        {
            ++report.nonFiniteValues;
            return;
        }
        if (v < 0.0f)
        {
            ++report.negativeValues;
            return;
        }
        report.maxDensity = std::max(report.maxDensity, double(v));
        // In 64 bits: a voxel at the ends of the 32-bit index range neither wraps nor loops.
        for (std::int64_t k = lo.z(); k <= std::int64_t(hi.z()); ++k)
            for (std::int64_t j = lo.y(); j <= std::int64_t(hi.y()); ++j)
                for (std::int64_t i = lo.x(); i <= std::int64_t(hi.x()); ++i)
                {
                    const std::int64_t ix = i - std::int64_t(box.min().x());
                    const std::int64_t iy =
                        yUp ? std::int64_t(box.max().z()) - k : j - std::int64_t(box.min().y());
                    const std::int64_t iz =
                        yUp ? j - std::int64_t(box.min().y()) : k - std::int64_t(box.min().z());
                    out.density[(std::size_t(iz / n) * std::size_t(out.ny) + std::size_t(iy / n)) *
                                    std::size_t(out.nx) +
                                std::size_t(ix / n)] += v;
                }
    };
    for (openvdb::FloatGrid::ValueOnCIter it = grid->cbeginValueOn(); it; ++it)
    {
        if (it.isVoxelValue())
            add(it.getCoord(), it.getCoord(), *it);
        else
        {
            openvdb::CoordBBox tile;
            it.getBoundingBox(tile);
            tile.intersect(box);
            add(tile.min(), tile.max(), *it);
        }
    }
    // Finite densities can still sum beyond a float over a block.
    for (float v : out.density)
        if (!std::isfinite(v))
            return where + "grid " + name +
                   "'s densities sum beyond a float in a block of downsample^3 voxels";
    return std::string();
}
} // namespace

std::string readVdbGrid(const VdbGridRequest& request, VdbGrid& out)
{
    out = VdbGrid();
    out.report.file = request.path;
    const std::string where = "OpenVDB file " + request.path + ": ";
    try
    {
        return readGrid(request, out, where);
    }
    catch (const std::ios_base::failure&)
    {
        return where + "truncated or corrupt: the file ends before its grids do";
    }
    catch (const std::exception& e)
    {
        return where + "cannot read: " + e.what();
    }
    catch (...)
    {
        return where + "cannot read: unknown error";
    }
}

} // namespace osgClouds
