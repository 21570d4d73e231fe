// osgclouds_bench info FILE [--time T] [--levels N] [--json]: what a cloud source holds, read
// the way the node would get it: a WRF file (.nc) through osgClouds::readWrf, an OpenVDB file
// (.vdb) through osgClouds::readVdb at its default scale, or anything the .clouds plugin reads. Prints the
// grid, its extent in metres, the largest extinction, the range of the cloudy columns' optical depths, the
// time steps, what was repaired, and the variables used and missing.
#include "BenchCommon.h"

#include <osgClouds/VolumeFile>
#include "Commands.h"

#include <osgClouds/CloudVolume>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <osgDB/FileNameUtils>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <limits>

namespace bench
{
using namespace osgClouds;

int runInfo(osg::ArgumentParser& args)
{
    if (args.argc() < 2 || args[1][0] == '-')
        throw UsageError("info needs a file: osgclouds_bench info FILE [--time T] [--levels N] [--json]");
    const std::string path = args[1];
    args.remove(1);
    WrfOptions o;
    // A time step index, fractional between two steps, as the plugin's time= takes it.
    const double time = readNumber(args, "--time", 0.0, 0.0, double(1 << 20), "a time step index");
    o.timeStep = int(std::floor(time));
    o.levels = int(readInteger(args, "--levels", 0, 0, 2048));
    const bool json = args.read("--json");
    rejectLeftovers(args);

    osg::ref_ptr<const CloudVolume> volume;
    WrfReport wrf;
    VdbReport vdb;
    std::string error;
    const bool isWrf = osgDB::getLowerCaseFileExtension(path) == "nc";
    const bool isVdb = osgDB::getLowerCaseFileExtension(path) == "vdb";
    if (isWrf)
        volume = readWrfAtTime(path, o, time, wrf, error);
    else
        volume = readVolumeFile(path, error, o, &wrf, &vdb);
    if (!volume)
        throw std::runtime_error(error);

    const VolumeGrid& g = volume->getGrid();
    const osg::BoundingBoxd box = g.bounds();
    // Optical depth of each column with any extinction, bottom to top.
    double tauMin = std::numeric_limits<double>::infinity(), tauMax = 0.0;
    std::size_t cloudyColumns = 0;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            double tau = 0.0;
            for (int k = 0; k < g.nz; ++k)
                tau += double(volume->extinction(i, j, k)) * g.dz(k);
            if (tau > 0.0)
            {
                ++cloudyColumns;
                tauMin = std::min(tauMin, tau);
                tauMax = std::max(tauMax, tau);
            }
        }
    if (cloudyColumns == 0)
        tauMin = 0.0;
    // One count of the values repaired: the reader's (taken as 0 or as no cloud) and the volume's.
    const std::size_t readerRepaired =
        isWrf   ? wrf.negativeMixingRatios + wrf.nonFiniteValues + wrf.implausibleValues
        : isVdb ? vdb.negativeValues + vdb.nonFiniteValues
                : 0;
    const std::size_t repaired = readerRepaired + volume->getReport().repaired();

    if (json)
    {
        Json j;
        j.field("command", "info")
            .field("file", path)
            .field("source", isWrf   ? "wrf"
                             : isVdb ? "openvdb"
                                     : "plugin")
            .field("nx", g.nx)
            .field("ny", g.ny)
            .field("nz", g.nz)
            .field("extent_m", std::vector<double>{box.xMax() - box.xMin(), box.yMax() - box.yMin(),
                                                   box.zMax() - box.zMin()})
            .field("z_range_m", std::vector<double>{box.zMin(), box.zMax()})
            .field("max_extinction", double(volume->getMaxExtinction()))
            .field("cloudy_columns", (long long)cloudyColumns)
            .field("column_optical_depth", std::vector<double>{tauMin, tauMax})
            .field("repaired", (long long)repaired);
        if (isWrf)
        {
            j.field("time_step", time)
                .field("time_steps", int(wrf.times.size()))
                .field("time", wrf.times[std::size_t(o.timeStep)])
                .field("negative_mixing_ratios", (long long)wrf.negativeMixingRatios)
                .field("non_finite_values", (long long)wrf.nonFiniteValues)
                .field("implausible_values", (long long)wrf.implausibleValues)
                .field("variables_used",
                       [&]
                       {
                           std::string s;
                           for (const std::string& u : wrf.used)
                               s += (s.empty() ? "" : ",") + u;
                           return s;
                       }())
                .field("variables_missing",
                       [&]
                       {
                           std::string s;
                           for (const std::string& m : wrf.missing)
                               s += (s.empty() ? "" : ",") + m;
                           return s;
                       }())
                .field("centre_lat_lon", std::vector<double>{wrf.centreLatitude, wrf.centreLongitude});
            // Where the grid is on the Earth (the volume's GeoReference).
            const GeoReference& geo = volume->getGeoReference();
            if (geo.valid)
                j.field("geo_projection", geo.projection)
                    .field("geo_map_proj", geo.projectionCode)
                    .field("geo_true_latitudes", std::vector<double>{geo.trueLatitude1, geo.trueLatitude2})
                    .field("geo_standard_longitude", geo.standardLongitude)
                    .field("geo_origin_lat_lon", std::vector<double>{geo.originLatitude, geo.originLongitude})
                    .field("geo_grid_rotation_deg", geo.gridRotation)
                    .field("geo_map_factor_range", std::vector<double>{geo.minMapFactor, geo.maxMapFactor})
                    .field("geo_spacing_error", geo.spacingError)
                    .field("geo_scale_source", geo.scaleSource);
        }
        if (isVdb)
            j.field("grid", vdb.gridName)
                .field("active_voxels", (long long)vdb.activeVoxels)
                .field("voxel_size", vdb.voxelSize)
                .field("max_density", vdb.maxDensity)
                .field("negative_densities", (long long)vdb.negativeValues)
                .field("non_finite_values", (long long)vdb.nonFiniteValues);
        std::cout << j.str() << std::endl;
        return 0;
    }
    std::printf("%s: %d x %d x %d cells, %.0f x %.0f x %.0f m (z %.0f..%.0f m)\n", path.c_str(), g.nx, g.ny,
                g.nz, box.xMax() - box.xMin(), box.yMax() - box.yMin(), box.zMax() - box.zMin(), box.zMin(),
                box.zMax());
    std::printf("max extinction %.4g 1/m; %zu cloudy columns, optical depth %.3g..%.3g\n",
                double(volume->getMaxExtinction()), cloudyColumns, tauMin, tauMax);
    if (isWrf)
        std::printf("%s\ntime step %g of %zu: %s\n", wrf.summary().c_str(), time, wrf.times.size(),
                    wrf.times[std::size_t(o.timeStep)].c_str());
    if (isVdb)
        std::printf("%s\n", vdb.summary().c_str());
    if (volume->getGeoReference().valid)
        std::printf("%s\n", volume->getGeoReference().summary().c_str());
    std::printf("%zu values repaired in all\n", repaired);
    return 0;
}

} // namespace bench
