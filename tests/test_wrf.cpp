// The WRF reader on the real file in ../shared/data (WRF V3.3.1, Thompson microphysics, 4 time
// steps, XLAT/XLONG/HGT without a Time dimension) and on broken inputs made here.
#include <osgClouds/WrfReader>

#include <netcdf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <fstream>
#include <string>
#include <vector>

using namespace osgClouds;

namespace
{
const std::string kWrf = std::string(OSGCLOUDS_SHARED_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";

bool haveFile(const std::string& path)
{
    std::ifstream f(path);
    return f.good();
}

// A variable of the real file at time t (or without Time), read directly.
std::vector<float> readDirect(const std::string& name, std::size_t t, std::size_t count)
{
    int id = -1, var = -1, ndims = 0;
    EXPECT_EQ(nc_open(kWrf.c_str(), NC_NOWRITE, &id), NC_NOERR);
    EXPECT_EQ(nc_inq_varid(id, name.c_str(), &var), NC_NOERR) << name;
    nc_inq_varndims(id, var, &ndims);
    std::vector<float> out(count);
    std::size_t start[4] = {t, 0, 0, 0}, counts[4] = {1, 0, 0, 0};
    int dims[4];
    nc_inq_vardimid(id, var, dims);
    for (int d = 0; d < ndims; ++d)
        nc_inq_dimlen(id, dims[d], &counts[d]);
    if (ndims == 4 || ndims == 3)
    {
        char first[NC_MAX_NAME + 1];
        nc_inq_dimname(id, dims[0], first);
        if (std::string(first) == "Time")
            counts[0] = 1;
        else
            start[0] = 0;
    }
    else
        start[0] = 0;
    EXPECT_EQ(nc_get_vara_float(id, var, start, counts, out.data()), NC_NOERR) << name;
    nc_close(id);
    return out;
}

// A small netCDF file with the given dimensions and no variables.
std::string makeNetcdf(const std::string& name, const std::vector<std::pair<std::string, std::size_t>>& dims)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    int id = -1;
    EXPECT_EQ(nc_create(path.c_str(), NC_CLOBBER, &id), NC_NOERR);
    for (const auto& d : dims)
    {
        int dim;
        EXPECT_EQ(nc_def_dim(id, d.first.c_str(), d.second, &dim), NC_NOERR);
    }
    nc_enddef(id);
    nc_close(id);
    return path;
}
} // namespace

TEST(WrfReader, ReadsTheRealFile)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf << " (../shared/data)";
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    EXPECT_EQ(report.westEast, 10);
    EXPECT_EQ(report.southNorth, 8);
    EXPECT_EQ(report.bottomTop, 27);
    ASSERT_EQ(report.times.size(), 4u);
    EXPECT_EQ(report.times[0], "2005-09-21_00:00:00");
    EXPECT_EQ(report.times[3], "2005-09-21_09:00:00");
    for (const char* name :
         {"QCLOUD", "QICE", "QSNOW", "QRAIN", "QGRAUP", "P", "PB", "T", "PH", "PHB", "QVAPOR"})
        EXPECT_NE(std::find(report.used.begin(), report.used.end(), name), report.used.end()) << name;
    EXPECT_TRUE(report.missing.empty());
    // Tibet: the domain centre near 30 N 87 E.
    EXPECT_NEAR(report.centreLatitude, 30.0, 3.0);
    EXPECT_NEAR(report.centreLongitude, 87.0, 3.0);
    const VolumeGrid& g = v->getGrid();
    EXPECT_EQ(g.nx, 10);
    EXPECT_EQ(g.ny, 8);
    EXPECT_EQ(g.nz, 54);
    EXPECT_DOUBLE_EQ(g.dx, 30000.0);
    EXPECT_TRUE(g.isUniformZ());
    EXPECT_GT(v->getMaxExtinction(), 0.0f);
    std::printf("[ wrf      ] %s; max extinction %.3g 1/m, grid %.0f..%.0f m\n", report.summary().c_str(),
                v->getMaxExtinction(), g.origin.z() + g.zLevels.front(), g.origin.z() + g.zLevels.back());
}

TEST(WrfReader, EveryColumnKeepsItsOpticalDepth)
{
    ASSERT_TRUE(haveFile(kWrf)) << kWrf;
    for (int t = 0; t < 4; ++t)
    {
        WrfOptions o;
        o.timeStep = t;
        WrfReport report;
        std::string error;
        osg::ref_ptr<CloudVolume> v = readWrf(kWrf, o, report, error);
        ASSERT_TRUE(v.valid()) << error;
        EXPECT_NEAR(report.columnDepthVolume, report.columnDepthModel, 1e-5 * report.columnDepthModel + 1e-12)
            << "time " << t;
    }
}

TEST(WrfReader, CloudWhereQcloudIsAndHeightsFromTheGeopotential)
{
    ASSERT_TRUE(haveFile(kWrf)) << kWrf;
    const std::size_t nx = 10, ny = 8, nz = 27;
    const std::vector<float> hgt = readDirect("HGT", 0, ny * nx); // 2-D, no Time in this file
    int cloudyCells = 0;
    for (int t = 0; t < 4; ++t)
    {
        SCOPED_TRACE("time step " + std::to_string(t));
        const std::vector<float> qc = readDirect("QCLOUD", std::size_t(t), nz * ny * nx);
        const std::vector<float> ph = readDirect("PH", std::size_t(t), (nz + 1) * ny * nx);
        const std::vector<float> phb = readDirect("PHB", std::size_t(t), (nz + 1) * ny * nx);
        WrfOptions o;
        o.timeStep = t;
        o.species = {WrfSpecies::defaults()[0]}; // cloud water alone
        WrfReport report;
        std::string error;
        osg::ref_ptr<CloudVolume> v = readWrf(kWrf, o, report, error);
        ASSERT_TRUE(v.valid()) << error;
        const VolumeGrid& g = v->getGrid();

        // The grid starts at the lowest surface, (PH + PHB) / g at level 0, which is the terrain.
        double lowest = 1e30;
        for (std::size_t c = 0; c < nx * ny; ++c)
        {
            const double z0 = (double(ph[c]) + double(phb[c])) / 9.81;
            lowest = std::min(lowest, z0);
            EXPECT_NEAR(z0, double(hgt[c]), 5.0) << "column " << c;
        }
        EXPECT_NEAR(g.origin.z() + g.zLevels.front(), lowest, 1e-6);

        // Each model cell with cloud water: the volume's cells at its heights in that column hold
        // extinction; a column with none holds none.
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
            {
                const std::size_t c = j * nx + i;
                bool any = false;
                for (std::size_t k = 0; k < nz; ++k)
                {
                    if (!(qc[k * ny * nx + c] > 0.0f))
                        continue;
                    any = true;
                    ++cloudyCells;
                    const double lo = (double(ph[k * ny * nx + c]) + double(phb[k * ny * nx + c])) / 9.81;
                    const double hi =
                        (double(ph[(k + 1) * ny * nx + c]) + double(phb[(k + 1) * ny * nx + c])) / 9.81;
                    const double mid = 0.5 * (lo + hi) - g.origin.z();
                    const int m = int((mid - g.zLevels.front()) / g.dz(0));
                    ASSERT_GE(m, 0);
                    ASSERT_LT(m, g.nz);
                    EXPECT_GT(v->extinction(int(i), int(j), m), 0.0f)
                        << "column " << i << " " << j << " layer " << k;
                }
                if (!any)
                {
                    for (int m = 0; m < g.nz; ++m)
                        EXPECT_EQ(v->extinction(int(i), int(j), m), 0.0f) << "column " << i << " " << j;
                }
            }
    }
    EXPECT_EQ(cloudyCells, 272)
        << "the file's README counts 272 of 8,640 cells with cloud water over the 4 steps";
}

TEST(WrfReader, BadInputsGiveClearErrors)
{
    WrfReport report;
    std::string error;
    EXPECT_FALSE(readWrf("/nonexistent/wrfout.nc", WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("/nonexistent/wrfout.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("cannot open"), std::string::npos) << error;

    const std::string text = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/not_netcdf.nc";
    std::ofstream(text) << "this is not netCDF\n";
    EXPECT_FALSE(readWrf(text, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("not_netcdf.nc"), std::string::npos) << error;

    // Truncated: the first 4 KiB of the real file.
    if (haveFile(kWrf))
    {
        std::ifstream in(kWrf, std::ios::binary);
        std::vector<char> head(4096);
        in.read(head.data(), std::streamsize(head.size()));
        const std::string cut = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/truncated.nc";
        std::ofstream(cut, std::ios::binary).write(head.data(), std::streamsize(head.size()));
        EXPECT_FALSE(readWrf(cut, WrfOptions(), report, error).valid());
        EXPECT_NE(error.find("truncated.nc"), std::string::npos) << error;
    }

    const std::string notWrf = makeNetcdf("not_wrf.nc", {{"x", 4}, {"y", 3}});
    EXPECT_FALSE(readWrf(notWrf, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("no dimension Time"), std::string::npos) << error;

    const std::string stag = makeNetcdf(
        "bad_stag.nc",
        {{"Time", 1}, {"bottom_top", 5}, {"bottom_top_stag", 5}, {"south_north", 2}, {"west_east", 2}});
    EXPECT_FALSE(readWrf(stag, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("bottom_top_stag is 5"), std::string::npos) << error;

    const std::string empty = makeNetcdf(
        "zero_dim.nc",
        {{"Time", 1}, {"bottom_top", 0}, {"bottom_top_stag", 1}, {"south_north", 2}, {"west_east", 2}});
    EXPECT_FALSE(readWrf(empty, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("bottom_top has length 0"), std::string::npos) << error;

    if (haveFile(kWrf))
    {
        WrfOptions late;
        late.timeStep = 9;
        EXPECT_FALSE(readWrf(kWrf, late, report, error).valid());
        EXPECT_NE(error.find("time step 9"), std::string::npos) << error;
        WrfOptions none;
        none.species = {WrfSpecies{"QHAIL"}};
        EXPECT_FALSE(readWrf(kWrf, none, report, error).valid());
        EXPECT_NE(error.find("none of the hydrometeor species"), std::string::npos) << error;
        EXPECT_EQ(report.missing.back(), "QHAIL");
    }
    WrfOptions bad;
    bad.timeStep = -1;
    EXPECT_FALSE(readWrf(kWrf, bad, report, error).valid());
    EXPECT_NE(error.find("timeStep"), std::string::npos) << error;
}
