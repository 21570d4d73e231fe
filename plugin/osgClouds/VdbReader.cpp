/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The OpenVDB reader: the definitions are at the top of <osgClouds/VdbReader>.
#include <osgClouds/Optics>
#include <osgClouds/VdbReader>

// OpenVDB's grid registry and its casts rely on its templates' type information being shared with
// the library: instantiated here under the library's hidden visibility they are not, and
// initialize() crashes (or the file reads as empty). Its headers keep default visibility.
#pragma GCC visibility push(default)
#include <openvdb/io/Stream.h>
#include <openvdb/openvdb.h>
#pragma GCC visibility pop

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <exception>
#include <fstream>
#include <sstream>

#define LC "[osgClouds::VdbReader] "

namespace osgClouds
{

std::string VdbOptions::validate() const
{
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    std::ostringstream out;
    if (!(std::isfinite(extinctionScale) && extinctionScale >= 0.0 && extinctionScale <= 1e3))
        out << "VdbOptions: extinctionScale = " << extinctionScale << " 1/m is not in [0, 1000]";
    else if (!positive(metresPerUnit) || metresPerUnit > 1e6)
        out << "VdbOptions: metresPerUnit = " << metresPerUnit << " is not in (0, 1e6]";
    else if (!std::isfinite(baseAltitude) || std::fabs(baseAltitude) > 1e6)
        out << "VdbOptions: baseAltitude = " << baseAltitude << " m is not in [-1e6, 1e6]";
    else if (up != 'y' && up != 'z')
        out << "VdbOptions: up = '" << up << "' is not 'y' or 'z'";
    else if (downsample < 1 || downsample > 64)
        out << "VdbOptions: downsample = " << downsample << " is not in [1, 64]";
    else if (!(albedo >= 0.0 && albedo <= 1.0))
        out << "VdbOptions: albedo = " << albedo << " is not in [0, 1]";
    else if (!(g > -1.0 && g < 1.0))
        out << "VdbOptions: g = " << g << " is not in (-1, 1)";
    else if (!(rayleighShare >= 0.0 && rayleighShare <= 1.0))
        out << "VdbOptions: rayleighShare = " << rayleighShare << " is not in [0, 1]";
    return out.str();
}

std::string VdbReport::summary() const
{
    std::ostringstream s;
    s << file << ": grid " << gridName << ", " << activeVoxels << " active voxels in [" << indexMin[0] << ", "
      << indexMin[1] << ", " << indexMin[2] << "]-[" << indexMax[0] << ", " << indexMax[1] << ", " << indexMax[2]
      << "], voxel " << voxelSize << " units, max density " << maxDensity << "; " << negativeValues
      << " negative and " << nonFiniteValues << " non-finite densities taken as 0";
    return s.str();
}

namespace
{
// Bytes per dense cell while reading: extinction and albedo (4 each), two lobe weights (8), and
// create()'s validation copy of the extinction.
const double kBytesPerCell = 20.0;

bool isAxisAlignedScale(const openvdb::math::Transform& transform)
{
    using namespace openvdb::math;
    const MapBase::ConstPtr map = transform.baseMap();
    return map->isType<UniformScaleMap>() || map->isType<UniformScaleTranslateMap>() ||
           map->isType<ScaleMap>() || map->isType<ScaleTranslateMap>() || map->isType<TranslationMap>();
}
} // namespace

osg::ref_ptr<CloudVolume> readVdb(const std::string& path, const VdbOptions& options, VdbReport& report,
                                  std::string& error)
{
    report = VdbReport();
    report.file = path;
    error = options.validate();
    if (!error.empty())
        return nullptr;
    const std::string where = "OpenVDB file " + path + ": ";
    try
    {
        openvdb::initialize();
        // Read as a stream: io::File reads a truncated file without a word (the missing values
        // become zeros). The stream throws at the first read past the end (caught below as a
        // truncation): OpenVDB would otherwise go on building the nodes a corrupt child mask
        // names from a failed stream (2 GB for a 26 kB file, found by fuzz_vdb), so what it
        // allocates stays bounded by what the file holds.
        std::ifstream in(path, std::ios::binary);
        if (!in)
        {
            error = where + "cannot open";
            return nullptr;
        }
        in.exceptions(std::ios::failbit | std::ios::badbit);
        openvdb::io::Stream stream(in, false);
        const openvdb::GridPtrVecPtr grids = stream.getGrids();
        if (!grids)
        {
            error = where + "truncated: the file ends before its grids do";
            return nullptr;
        }
        // The grid: the one named, else "density", else the only float grid.
        std::string name = options.grid;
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
            {
                error = where + (floatGrids.empty() ? "no float grid in the file"
                                                    : "several float grids and none named density; name one");
                return nullptr;
            }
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
        {
            error = where + (named ? "grid " + name + " is not a float grid" : "no grid named " + name);
            return nullptr;
        }
        report.gridName = name;

        const openvdb::math::Transform& transform = grid->transform();
        const openvdb::Vec3d voxel = transform.voxelSize();
        if (!isAxisAlignedScale(transform) || std::fabs(voxel.x() - voxel.y()) > 1e-6 * voxel.x() ||
            std::fabs(voxel.x() - voxel.z()) > 1e-6 * voxel.x() || !(voxel.x() > 0.0))
        {
            error = where + "grid " + name + "'s transform (" + transform.mapType() +
                    ") is not a uniform axis-aligned scale; only cubic voxels are read";
            return nullptr;
        }
        report.voxelSize = voxel.x();
        report.activeVoxels = grid->activeVoxelCount();
        if (report.activeVoxels == 0)
        {
            error = where + "grid " + name + " has no active voxels";
            return nullptr;
        }
        const openvdb::CoordBBox box = grid->evalActiveVoxelBoundingBox();
        for (int a = 0; a < 3; ++a)
        {
            report.indexMin[a] = box.min()[a];
            report.indexMax[a] = box.max()[a];
        }
        // Index extents in the file's axes, then the volume's (x, y, z) with z up.
        const std::uint64_t ext[3] = {std::uint64_t(box.max()[0]) - std::uint64_t(box.min()[0]) + 1u,
                                      std::uint64_t(std::int64_t(box.max()[1]) - box.min()[1]) + 1u,
                                      std::uint64_t(std::int64_t(box.max()[2]) - box.min()[2]) + 1u};
        const int n = options.downsample;
        const std::uint64_t fx = ext[0], fy = options.up == 'y' ? ext[2] : ext[1],
                            fz = options.up == 'y' ? ext[1] : ext[2];
        const std::uint64_t nx = (fx + n - 1) / n, ny = (fy + n - 1) / n, nz = (fz + n - 1) / n;
        const std::uint64_t budget = options.memoryBudget ? options.memoryBudget : defaultVolumeBudget();
        error = checkVolumeBudget(where + "grid " + name, nx, ny, nz, kBytesPerCell, budget);
        if (!error.empty())
        {
            // The smallest downsample that would fit.
            for (int d = n + 1; d <= 64; ++d)
                if (checkVolumeBudget("", (fx + d - 1) / d, (fy + d - 1) / d, (fz + d - 1) / d, kBytesPerCell,
                                      budget)
                        .empty())
                {
                    error += "; downsample=" + std::to_string(d) + " would fit";
                    break;
                }
            return nullptr;
        }
        if (nx > std::uint64_t(1) << 30 || ny > std::uint64_t(1) << 30 || nz > std::uint64_t(1) << 30)
        {
            error = where + "grid " + name + " is too wide for a volume";
            return nullptr;
        }

        const double cell = voxel.x() * options.metresPerUnit * double(n);
        CloudVolume::Fields f;
        f.grid = VolumeGrid::uniform(int(nx), int(ny), int(nz),
                                     osg::Vec3d(-0.5 * cell * double(nx), -0.5 * cell * double(ny),
                                                options.baseAltitude),
                                     osg::Vec3d(cell, cell, cell));
        f.extinction.assign(f.grid.voxelCount(), 0.0f);
        const double mean = options.extinctionScale / (double(n) * double(n) * double(n));
        // Adds density v over the file's index box [lo, hi] (a voxel, or an active tile).
        auto add = [&](const openvdb::Coord& lo, const openvdb::Coord& hi, float v) {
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
            for (int k = lo.z(); k <= hi.z(); ++k)
                for (int j = lo.y(); j <= hi.y(); ++j)
                    for (int i = lo.x(); i <= hi.x(); ++i)
                    {
                        const std::int64_t ix = i - box.min().x();
                        const std::int64_t iy = options.up == 'y' ? box.max().z() - k : j - box.min().y();
                        const std::int64_t iz = options.up == 'y' ? j - box.min().y() : k - box.min().z();
                        f.extinction[f.grid.index(int(ix / n), int(iy / n), int(iz / n))] += float(mean * v);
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
        f.albedo.assign(1, float(options.albedo));
        f.lobes = PhaseLobes::rayleighSchlick(optics::schlickKFromG(options.g));
        f.phaseWeights.resize(2 * f.extinction.size());
        for (std::size_t c = 0; c < f.extinction.size(); ++c)
        {
            f.phaseWeights[2 * c] = float(options.rayleighShare);
            f.phaseWeights[2 * c + 1] = float(1.0 - options.rayleighShare);
        }
        CloudVolume::Report volumeReport;
        osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(f), CloudVolume::REJECT, volumeReport);
        if (!volume)
        {
            error = where + volumeReport.error;
            return nullptr;
        }
        volume->setName(path);
        OSG_NOTICE << LC << report.summary() << std::endl;
        return volume;
    }
    catch (const std::ios_base::failure&)
    {
        error = where + "truncated or corrupt: the file ends before its grids do";
    }
    catch (const std::exception& e)
    {
        error = where + "cannot read: " + e.what();
    }
    catch (...)
    {
        error = where + "cannot read: unknown error";
    }
    return nullptr;
}

} // namespace osgClouds
