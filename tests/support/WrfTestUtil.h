// Helpers of the WRF reader's tests (tests/test_wrf*.cpp, one executable): the real file, its
// variables read directly with netCDF, and small netCDF files made here.
#ifndef OSGCLOUDS_TESTS_WRFTESTUTIL_H
#define OSGCLOUDS_TESTS_WRFTESTUTIL_H

#include <osgClouds/WrfReader>

#include <netcdf.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <fstream>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace wrftest
{
const std::string kWrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";

inline bool haveFile(const std::string& path)
{
    std::ifstream f(path);
    return f.good();
}

// A variable of the real file at time t (or without Time), read directly.
inline std::vector<float> readDirect(const std::string& name, std::size_t t, std::size_t count)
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
inline std::string makeNetcdf(const std::string& name,
                              const std::vector<std::pair<std::string, std::size_t>>& dims)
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
// A minimal WRF-like file: 2 time steps of a 3 x 2 column grid with 4 layers, uniform 500 m
// layers from 1000 m, standard-ish state, QCLOUD with one NaN and one slightly negative value,
// no QICE (and no other species), XLAT without a Time dimension. With withHgt, HGT(Time, y, x):
// the model's 1000 m surface but 1234 m in column 0, a NaN in column 1 and 20 km in column 2.
inline std::string makeSyntheticWrf(const std::string& name, bool withHgt = false)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    int id = -1;
    EXPECT_EQ(nc_create(path.c_str(), NC_CLOBBER, &id), NC_NOERR);
    int t, z, zs, y, x;
    nc_def_dim(id, "Time", 2, &t);
    nc_def_dim(id, "bottom_top", 4, &z);
    nc_def_dim(id, "bottom_top_stag", 5, &zs);
    nc_def_dim(id, "south_north", 2, &y);
    nc_def_dim(id, "west_east", 3, &x);
    const double dx = 3000.0;
    nc_put_att_double(id, NC_GLOBAL, "DX", NC_DOUBLE, 1, &dx);
    nc_put_att_double(id, NC_GLOBAL, "DY", NC_DOUBLE, 1, &dx);
    const int mass[4] = {t, z, y, x}, stag[4] = {t, zs, y, x}, plane[2] = {y, x};
    int vP, vPB, vT, vPH, vPHB, vQC, vLat;
    nc_def_var(id, "P", NC_FLOAT, 4, mass, &vP);
    nc_def_var(id, "PB", NC_FLOAT, 4, mass, &vPB);
    nc_def_var(id, "T", NC_FLOAT, 4, mass, &vT);
    nc_def_var(id, "PH", NC_FLOAT, 4, stag, &vPH);
    nc_def_var(id, "PHB", NC_FLOAT, 4, stag, &vPHB);
    nc_def_var(id, "QCLOUD", NC_FLOAT, 4, mass, &vQC);
    nc_def_var(id, "XLAT", NC_FLOAT, 2, plane, &vLat);
    int vHgt = -1;
    const int timePlane[3] = {t, y, x};
    if (withHgt)
        nc_def_var(id, "HGT", NC_FLOAT, 3, timePlane, &vHgt);
    nc_enddef(id);
    if (withHgt)
    {
        std::vector<float> hgt(2 * 6, 1000.0f);
        hgt[0] = 1234.0f;
        hgt[1] = std::numeric_limits<float>::quiet_NaN();
        hgt[2] = 20000.0f;
        nc_put_var_float(id, vHgt, hgt.data());
    }
    std::vector<float> P(2 * 4 * 6, 0.0f), PB(2 * 4 * 6), T(2 * 4 * 6, 0.0f), PH(2 * 5 * 6, 0.0f),
        PHB(2 * 5 * 6), QC(2 * 4 * 6, 0.0f), lat(6, 45.0f);
    for (int s = 0; s < 2; ++s)
        for (int k = 0; k < 5; ++k)
            for (int c = 0; c < 6; ++c)
            {
                PHB[(s * 5 + k) * 6 + c] = float(9.81 * (1000.0 + 500.0 * k));
                if (k < 4)
                    PB[(s * 4 + k) * 6 + c] = float(90000.0 - 5000.0 * k);
            }
    QC[(0 * 4 + 1) * 6 + 0] = 1e-3f;                                   // cloud, time 0, layer 1, column 0
    QC[(0 * 4 + 2) * 6 + 1] = std::numeric_limits<float>::quiet_NaN(); // a NaN
    QC[(0 * 4 + 2) * 6 + 2] = -1e-9f;                                  // slightly negative
    QC[(0 * 4 + 3) * 6 + 3] = 2e30f;                                   // corrupt (found by fuzz_wrf)
    T[(0 * 4 + 3) * 6 + 4] = -299.999f;                                // 0.001 K: an absurd air density
    nc_put_var_float(id, vP, P.data());
    nc_put_var_float(id, vPB, PB.data());
    nc_put_var_float(id, vT, T.data());
    nc_put_var_float(id, vPH, PH.data());
    nc_put_var_float(id, vPHB, PHB.data());
    nc_put_var_float(id, vQC, QC.data());
    nc_put_var_float(id, vLat, lat.data());
    nc_close(id);
    return path;
}
} // namespace wrftest

using namespace wrftest;

#endif
