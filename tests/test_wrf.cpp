// The WRF reader on the real file in tests/data (WRF V3.3.1, Thompson microphysics, 4 time
// steps, XLAT/XLONG/HGT without a Time dimension) and on broken inputs made here.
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

namespace
{
const std::string kWrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";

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
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf << " (tests/data)";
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
    // DX on the Lambert plane; on the Earth DX / m, m within 0.1 % of 1 between the true latitudes.
    EXPECT_NEAR(g.dx, 30000.0, 30.0);
    EXPECT_DOUBLE_EQ(g.dx, 30000.0 / report.geo.meanMapFactorX);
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

namespace
{
// A minimal WRF-like file: 2 time steps of a 3 x 2 column grid with 4 layers, uniform 500 m
// layers from 1000 m, standard-ish state, QCLOUD with one NaN and one slightly negative value,
// no QICE (and no other species), XLAT without a Time dimension.
std::string makeSyntheticWrf(const std::string& name)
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
    nc_enddef(id);
    std::vector<float> P(2 * 4 * 6, 0.0f), PB(2 * 4 * 6), T(2 * 4 * 6, 0.0f), PH(2 * 5 * 6, 0.0f), PHB(2 * 5 * 6),
        QC(2 * 4 * 6, 0.0f), lat(6, 45.0f);
    for (int s = 0; s < 2; ++s)
        for (int k = 0; k < 5; ++k)
            for (int c = 0; c < 6; ++c)
            {
                PHB[(s * 5 + k) * 6 + c] = float(9.81 * (1000.0 + 500.0 * k));
                if (k < 4)
                    PB[(s * 4 + k) * 6 + c] = float(90000.0 - 5000.0 * k);
            }
    QC[(0 * 4 + 1) * 6 + 0] = 1e-3f;                                  // cloud, time 0, layer 1, column 0
    QC[(0 * 4 + 2) * 6 + 1] = std::numeric_limits<float>::quiet_NaN(); // a NaN
    QC[(0 * 4 + 2) * 6 + 2] = -1e-9f;                                 // slightly negative
    QC[(0 * 4 + 3) * 6 + 3] = 2e30f;                                  // corrupt (found by fuzz_wrf)
    T[(0 * 4 + 3) * 6 + 4] = -299.999f;                               // 0.001 K: an absurd air density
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
} // namespace

TEST(WrfReader, RealFileQuirksAreHandledAndCounted)
{
    const std::string path = makeSyntheticWrf("synthetic_wrf.nc");
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(path, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    EXPECT_EQ(report.nonFiniteValues, 1u);
    EXPECT_EQ(report.negativeMixingRatios, 1u);
    EXPECT_EQ(report.implausibleValues, 2u);
    EXPECT_NE(report.summary().find("2 implausible values"), std::string::npos) << report.summary();
    EXPECT_LT(v->getMaxExtinction(), 1.0f) << "a corrupt value became cloud";
    for (const char* missing : {"QVAPOR", "QICE", "QSNOW", "QRAIN", "QGRAUP"})
        EXPECT_NE(std::find(report.missing.begin(), report.missing.end(), missing), report.missing.end()) << missing;
    EXPECT_EQ(report.times.size(), 2u); // no Times variable: indices
    EXPECT_EQ(report.times[1], "1");
    // The one cloudy cell: 1000 + 500..1000 m in column 0, beta = 3 rho q / (2 rho_w r) with
    // rho = p / (Rd T), T = 300 K (p / 1e5)^0.2857 at p = 85 kPa.
    const VolumeGrid& g = v->getGrid();
    EXPECT_NEAR(g.origin.z() + g.zLevels.front(), 1000.0, 1e-3);
    const double tAir = 300.0 * std::pow(0.85, 0.2857);
    const double rho = 85000.0 / (287.05 * tAir);
    const double beta = 3.0 * rho * 1e-3 / (2.0 * 1000.0 * 10e-6);
    double column = 0.0;
    for (int k = 0; k < g.nz; ++k)
        column += double(v->extinction(0, 0, k)) * g.dz(k);
    EXPECT_NEAR(column, beta * 500.0, 1e-4 * beta * 500.0);
    // Columns 1 and 2 hold nothing (the NaN and the negative value were taken as 0).
    for (int i = 1; i < 3; ++i)
        for (int k = 0; k < g.nz; ++k)
            EXPECT_EQ(v->extinction(i, 0, k), 0.0f);
}

// ---------------------------------------------------------------------------------------------
// Time steps: all of them on one grid, and the weather between them.

namespace
{
double totalDepth(const CloudVolume& v)
{
    double tau = 0.0;
    const VolumeGrid& g = v.getGrid();
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
                tau += double(v.extinction(i, j, k)) * g.dz(k);
    return tau;
}
} // namespace

TEST(WrfSequence, EveryTimeStepOnOneGridAtItsTime)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf << " (tests/data)";
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolumeSequence> seq = readWrfSequence(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(seq.valid()) << error;
    ASSERT_EQ(seq->getNumSteps(), 4u);
    // 2005-09-21 00, 03, 06, 09 UTC.
    ASSERT_EQ(report.stepSeconds.size(), 4u);
    for (unsigned t = 0; t < 4; ++t)
    {
        EXPECT_DOUBLE_EQ(seq->getTime(t), 10800.0 * t);
        EXPECT_DOUBLE_EQ(report.stepSeconds[t], 10800.0 * t);
    }
    // One grid for all; each step keeps the optical depth its own read has (the remap is
    // conservative whatever the span), and the steps differ (the weather moves).
    double previous = -1.0;
    for (unsigned t = 0; t < 4; ++t)
    {
        const VolumeGrid& g = seq->getStep(t)->getGrid();
        EXPECT_EQ(g.zLevels, seq->getStep(0)->getGrid().zLevels);
        WrfOptions one;
        one.timeStep = int(t);
        WrfReport r1;
        osg::ref_ptr<CloudVolume> single = readWrf(kWrf, one, r1, error);
        ASSERT_TRUE(single.valid()) << error;
        const double a = totalDepth(*seq->getStep(t)), b = totalDepth(*single);
        EXPECT_NEAR(a, b, 1e-5 * b) << "step " << t;
        EXPECT_NE(a, previous);
        previous = a;
    }
}

TEST(WrfSequence, BetweenStepsTheOpticalDepthMovesLinearly)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf;
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolumeSequence> seq = readWrfSequence(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(seq.valid()) << error;
    const CloudVolume &a = *seq->getStep(0), &b = *seq->getStep(1);
    const osg::BoundingBoxd box = a.getGrid().bounds();
    // A slant path through the domain.
    const osg::Vec3d p0(box.xMin() + 1.0, box.yMin() + 1.0, box.zMin() + 1.0),
        p1(box.xMax() - 1.0, box.yMax() - 1.0, box.zMin() + 0.6 * (box.zMax() - box.zMin()));
    const double ta = a.opticalDepth(p0, p1), tb = b.opticalDepth(p0, p1);
    ASSERT_GT(ta + tb, 0.0);
    for (double s : {0.25, 0.5, 0.75})
    {
        osg::ref_ptr<const CloudVolume> mid = seq->atTime(s * 10800.0);
        ASSERT_TRUE(mid.valid());
        EXPECT_NEAR(mid->opticalDepth(p0, p1), (1.0 - s) * ta + s * tb, 1e-5 * (ta + tb)) << s;
        EXPECT_NEAR(seq->stepAt(s * 10800.0), s, 1e-12);
    }
    // A cell with scattering in both steps: albedo and lobe shares are scattering-weighted.
    const std::vector<float>&ea = a.getExtinction(), &eb = b.getExtinction();
    std::size_t c = 0;
    while (c < ea.size() && !(ea[c] > 0.0f && eb[c] > 0.0f))
        ++c;
    ASSERT_LT(c, ea.size());
    osg::ref_ptr<const CloudVolume> half = seq->atStep(0.5);
    const double sa = double(ea[c]) * a.getAlbedo()[c], sb = double(eb[c]) * b.getAlbedo()[c];
    EXPECT_NEAR(half->getExtinction()[c], 0.5 * (ea[c] + eb[c]), 1e-6 * ea[c]);
    EXPECT_NEAR(half->getAlbedo()[c], 0.5 * (sa + sb) / (0.5 * (ea[c] + eb[c])), 1e-6);
    auto share = [](const CloudVolume& v, std::size_t cell) {
        const std::vector<float>& w = v.getPhaseWeights();
        return double(w[2 * cell]) / (double(w[2 * cell]) + double(w[2 * cell + 1]));
    };
    EXPECT_NEAR(share(*half, c), (sa * share(a, c) + sb * share(b, c)) / (sa + sb), 1e-6);
    // The ends and beyond are the steps themselves, shared.
    EXPECT_EQ(seq->atTime(-5.0).get(), seq->getStep(0));
    EXPECT_EQ(seq->atTime(1e9).get(), seq->getStep(3));
    EXPECT_EQ(seq->atStep(2.0).get(), seq->getStep(2));
}

TEST(WrfSequence, MismatchedStepsAndBadTimesAreRefused)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf;
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> a = readWrf(kWrf, WrfOptions(), report, error);
    WrfOptions other;
    other.levels = 20;
    osg::ref_ptr<CloudVolume> b = readWrf(kWrf, other, report, error);
    ASSERT_TRUE(a.valid() && b.valid()) << error;
    osg::ref_ptr<CloudVolumeSequence> seq = new CloudVolumeSequence;
    ASSERT_TRUE(seq->addStep(0.0, a.get(), error)) << error;
    EXPECT_FALSE(seq->addStep(10.0, b.get(), error));
    EXPECT_NE(error.find("grids differ"), std::string::npos) << error;
    EXPECT_FALSE(seq->addStep(0.0, a.get(), error));
    EXPECT_NE(error.find("does not come after"), std::string::npos) << error;
    EXPECT_FALSE(seq->addStep(std::numeric_limits<double>::quiet_NaN(), a.get(), error));
    EXPECT_FALSE(seq->addStep(20.0, nullptr, error));
    EXPECT_EQ(seq->getNumSteps(), 1u);
    EXPECT_FALSE(interpolateVolumes(*a, *b, 0.5, error).valid());
    EXPECT_FALSE(interpolateVolumes(*a, *a, 1.5, error).valid());
    EXPECT_NE(error.find("1.5"), std::string::npos) << error;
}

TEST(WrfReader, AGridBeyondTheMemoryBudgetIsRefusedBeforeReading)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf;
    WrfOptions o;
    o.memoryBudget = 64 * 1024; // 64 KB: the 10 x 8 x 28 model grid needs about 220 KB
    WrfReport report;
    std::string error;
    EXPECT_FALSE(readWrf(kWrf, o, report, error).valid());
    EXPECT_NE(error.find("memory budget"), std::string::npos) << error;
    EXPECT_NE(error.find(kWrf), std::string::npos) << error;
    EXPECT_TRUE(report.used.empty()) << "nothing is read before the check";
    // Levels beyond the budget too (the model grid fits).
    o.memoryBudget = 1 << 20;
    o.levels = 2048;
    EXPECT_FALSE(readWrfSequence(kWrf, o, report, error).valid());
    EXPECT_NE(error.find("volume"), std::string::npos) << error;
    EXPECT_NE(error.find("2048"), std::string::npos) << error;
    // The budget helper: overflow-safe, names the sizes.
    EXPECT_TRUE(checkVolumeBudget("x", 10, 10, 10, 4.0, 4000).empty());
    EXPECT_FALSE(checkVolumeBudget("x", 10, 10, 10, 4.0, 3999).empty());
    const std::string huge = checkVolumeBudget("grid", 1u << 31, 1u << 31, 1u << 31, 20.0, 1u << 30);
    EXPECT_NE(huge.find("2147483648 x 2147483648 x 2147483648"), std::string::npos) << huge;
    EXPECT_GT(defaultVolumeBudget(), std::uint64_t(1) << 24);
}

TEST(WrfReader, AHeaderDeclaringMoreThanTheFileHoldsIsRefusedBeforeTheLibraryAllocatesIt)
{
    // A classic netCDF header whose one global attribute declares 2^31 - 1 characters in a file of
    // 40 bytes (libnetcdf would allocate them first: 2 GB, found by fuzz_wrf). Refused at once,
    // naming the byte; a header declaring 2^30 dimensions likewise.
    auto write = [](const std::string& name, const std::vector<unsigned char>& bytes) {
        const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
        std::ofstream(path, std::ios::binary).write(reinterpret_cast<const char*>(bytes.data()),
                                                    std::streamsize(bytes.size()));
        return path;
    };
    const std::vector<unsigned char> attribute = {'C', 'D', 'F', 1, 0, 0, 0, 0, // numrecs
                                                  0, 0, 0, 0, 0, 0, 0, 0,       // no dimensions
                                                  0, 0, 0, 0x0C, 0, 0, 0, 1,    // one global attribute
                                                  0, 0, 0, 1, 'A', 0, 0, 0,     // named A
                                                  0, 0, 0, 2, 0x7F, 0xFF, 0xFF, 0xFF}; // NC_CHAR x 2^31-1
    WrfReport report;
    std::string error;
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(readWrf(write("huge_attribute.nc", attribute), WrfOptions(), report, error).valid());
    const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_NE(error.find("corrupt netCDF header at byte 40"), std::string::npos) << error;
    EXPECT_NE(error.find("2147483647"), std::string::npos) << error;
    EXPECT_LT(ms, 1000.0) << "the header should be refused before anything is allocated";
    const std::vector<unsigned char> dims = {'C', 'D', 'F', 1, 0, 0, 0, 0, 0, 0, 0, 0x0A, 0x40, 0, 0, 0, 0, 0, 0, 0};
    EXPECT_FALSE(readWrf(write("huge_dimensions.nc", dims), WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("corrupt netCDF header"), std::string::npos) << error;
    // The real file's header is sound.
    EXPECT_TRUE(readWrf(kWrf, WrfOptions(), report, error).valid()) << error;
}

// ---------------------------------------------------------------------------------------------
// Placement on the Earth: cell-centre distances against great circles of XLAT/XLONG.

namespace
{
const double kPi = 3.14159265358979323846;
const double kRad = kPi / 180.0;
const double kEarth = 6370000.0; // WRF's sphere

// Great-circle distance on WRF's sphere (haversine: exact on a sphere, sound at these ranges).
double greatCircle(double lat1, double lon1, double lat2, double lon2)
{
    const double a = std::pow(std::sin(0.5 * (lat2 - lat1) * kRad), 2.0) +
                     std::cos(lat1 * kRad) * std::cos(lat2 * kRad) * std::pow(std::sin(0.5 * (lon2 - lon1) * kRad), 2.0);
    return 2.0 * kEarth * std::asin(std::min(1.0, std::sqrt(a)));
}

// Worst relative difference, over every pair of mass points, between the distance of their cells'
// centres on a grid of spacing dx, dy and the great circle between their XLAT/XLONG.
double worstDistanceError(const std::vector<float>& lat, const std::vector<float>& lon, int nx, int ny, double dx,
                          double dy)
{
    double worst = 0.0;
    const int n = nx * ny;
    for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b)
        {
            const double di = double(b % nx - a % nx) * dx, dj = double(b / nx - a / nx) * dy;
            const double grid = std::sqrt(di * di + dj * dj);
            const double earth = greatCircle(lat[a], lon[a], lat[b], lon[b]);
            worst = std::max(worst, std::fabs(grid / earth - 1.0));
        }
    return worst;
}

// The forward and inverse formulas of WRF's projections on its sphere (Snyder, Map Projections -
// A Working Manual, USGS Professional Paper 1395), to write synthetic files.
struct TestProjection
{
    int code = 3; // MAP_PROJ
    double truelat1 = 0.0, standLon = 0.0;

    // Mercator true at truelat1: eqs. 7-1, 7-2 scaled by k0 = cos(phi1). Polar stereographic
    // (north): eqs. 21-5..21-7 with k0 = (1 + sin phi1) / 2. Latitude-longitude: eqs. 12-1, 12-2
    // with phi1 = 0 (DX is a distance at the equator).
    void forward(double lat, double lon, double& x, double& y) const
    {
        const double phi = lat * kRad, dl = (lon - standLon) * kRad, p1 = truelat1 * kRad;
        if (code == 3)
        {
            x = kEarth * std::cos(p1) * dl;
            y = kEarth * std::cos(p1) * std::log(std::tan(0.25 * kPi + 0.5 * phi));
        }
        else if (code == 2)
        {
            const double rho = 2.0 * kEarth * 0.5 * (1.0 + std::sin(p1)) * std::tan(0.25 * kPi - 0.5 * phi);
            x = rho * std::sin(dl);
            y = -rho * std::cos(dl);
        }
        else
        {
            x = kEarth * dl;
            y = kEarth * phi;
        }
    }
    // Inverses: eqs. 7-4, 7-5; 20-14 and 20-16 with c from 21-15; 12-5, 12-6.
    void inverse(double x, double y, double& lat, double& lon) const
    {
        const double p1 = truelat1 * kRad;
        double phi, dl;
        if (code == 3)
        {
            const double r = kEarth * std::cos(p1);
            phi = 0.5 * kPi - 2.0 * std::atan(std::exp(-y / r));
            dl = x / r;
        }
        else if (code == 2)
        {
            const double k0 = 0.5 * (1.0 + std::sin(p1));
            const double c = 2.0 * std::atan(std::hypot(x, y) / (2.0 * kEarth * k0));
            phi = std::asin(std::cos(c));
            dl = std::atan2(x, -y);
        }
        else
        {
            phi = y / kEarth;
            dl = x / kEarth;
        }
        lat = phi / kRad;
        lon = standLon + dl / kRad;
    }
    // The map factor: eq. 7-3 (Mercator), 21-4 at the pole (polar stereographic), 1 / cos(phi)
    // along the parallels and 1 along the meridians (latitude-longitude).
    double mapFactor(double lat, bool yAxis) const
    {
        const double phi = lat * kRad, p1 = truelat1 * kRad;
        if (code == 3)
            return std::cos(p1) / std::cos(phi);
        if (code == 2)
            return (1.0 + std::sin(p1)) / (1.0 + std::sin(phi));
        return yAxis ? 1.0 : 1.0 / std::cos(phi);
    }
};

struct SyntheticGrid
{
    int mapProj = 3;
    TestProjection projection;
    int nx = 24, ny = 6;
    float dx = 20000.0f, dy = 20000.0f;
    double cenLat = 24.5, cenLon = 120.0;
    // Which map factors the file has: none, MAPFAC_M, MAPFAC_M with MAPFAC_U and MAPFAC_V, or
    // MAPFAC_MX and MAPFAC_MY.
    enum Factors
    {
        NO_FACTORS,
        M,
        M_U_V,
        MX_MY
    } factors = M_U_V;
    int steps = 1;
    // A moving nest: XLAT/XLONG with Time, the domain moving east by this much each step.
    double driftPerStep = 0.0;
    bool latLonInTime = false;
};

// A WRF-like file on a projected grid: XLAT/XLONG from the projection's inverse formulas at the
// mass points (the plane's centre at CEN_LAT, CEN_LON), map factors from its formulas, two layers
// of a standard-ish state with cloud water in the lower.
std::string makeProjectedWrf(const std::string& name, const SyntheticGrid& s)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    int id = -1;
    EXPECT_EQ(nc_create(path.c_str(), NC_CLOBBER, &id), NC_NOERR);
    const std::size_t nx = std::size_t(s.nx), ny = std::size_t(s.ny), nt = std::size_t(s.steps), nz = 2;
    int t, z, zs, y, x, xs, ys;
    nc_def_dim(id, "Time", nt, &t);
    nc_def_dim(id, "bottom_top", nz, &z);
    nc_def_dim(id, "bottom_top_stag", nz + 1, &zs);
    nc_def_dim(id, "south_north", ny, &y);
    nc_def_dim(id, "west_east", nx, &x);
    nc_def_dim(id, "south_north_stag", ny + 1, &ys);
    nc_def_dim(id, "west_east_stag", nx + 1, &xs);
    const float truelat = float(s.projection.truelat1), stand = float(s.projection.standLon),
                cenLat = float(s.cenLat), cenLon = float(s.cenLon);
    nc_put_att_float(id, NC_GLOBAL, "DX", NC_FLOAT, 1, &s.dx);
    nc_put_att_float(id, NC_GLOBAL, "DY", NC_FLOAT, 1, &s.dy);
    nc_put_att_int(id, NC_GLOBAL, "MAP_PROJ", NC_INT, 1, &s.mapProj);
    nc_put_att_float(id, NC_GLOBAL, "TRUELAT1", NC_FLOAT, 1, &truelat);
    nc_put_att_float(id, NC_GLOBAL, "TRUELAT2", NC_FLOAT, 1, &truelat);
    nc_put_att_float(id, NC_GLOBAL, "STAND_LON", NC_FLOAT, 1, &stand);
    nc_put_att_float(id, NC_GLOBAL, "CEN_LAT", NC_FLOAT, 1, &cenLat);
    nc_put_att_float(id, NC_GLOBAL, "CEN_LON", NC_FLOAT, 1, &cenLon);
    nc_put_att_float(id, NC_GLOBAL, "MOAD_CEN_LAT", NC_FLOAT, 1, &cenLat);
    const int mass[4] = {t, z, y, x}, stag[4] = {t, zs, y, x};
    const int plane[3] = {t, y, x}, uPlane[2] = {y, xs}, vPlane[2] = {ys, x};
    const int geoDims = s.latLonInTime ? 3 : 2;
    const int* geoPlane = s.latLonInTime ? plane : plane + 1;
    int vP, vPB, vT, vPH, vPHB, vQC, vLat, vLon, vM = -1, vU = -1, vV = -1, vMY = -1;
    nc_def_var(id, "P", NC_FLOAT, 4, mass, &vP);
    nc_def_var(id, "PB", NC_FLOAT, 4, mass, &vPB);
    nc_def_var(id, "T", NC_FLOAT, 4, mass, &vT);
    nc_def_var(id, "PH", NC_FLOAT, 4, stag, &vPH);
    nc_def_var(id, "PHB", NC_FLOAT, 4, stag, &vPHB);
    nc_def_var(id, "QCLOUD", NC_FLOAT, 4, mass, &vQC);
    nc_def_var(id, "XLAT", NC_FLOAT, geoDims, geoPlane, &vLat);
    nc_def_var(id, "XLONG", NC_FLOAT, geoDims, geoPlane, &vLon);
    if (s.factors == SyntheticGrid::M || s.factors == SyntheticGrid::M_U_V)
        nc_def_var(id, "MAPFAC_M", NC_FLOAT, 2, plane + 1, &vM);
    if (s.factors == SyntheticGrid::M_U_V)
    {
        nc_def_var(id, "MAPFAC_U", NC_FLOAT, 2, uPlane, &vU);
        nc_def_var(id, "MAPFAC_V", NC_FLOAT, 2, vPlane, &vV);
    }
    if (s.factors == SyntheticGrid::MX_MY)
    {
        nc_def_var(id, "MAPFAC_MX", NC_FLOAT, 2, plane + 1, &vM);
        nc_def_var(id, "MAPFAC_MY", NC_FLOAT, 2, plane + 1, &vMY);
    }
    nc_enddef(id);

    const TestProjection& p = s.projection;
    double xc, yc;
    p.forward(s.cenLat, s.cenLon, xc, yc);
    // The latitude at plane point (i, j) of the grid (fractional indices for staggered points).
    auto at = [&](double i, double j, double shift, double& lat, double& lon) {
        p.inverse(xc + shift + (i - 0.5 * double(nx - 1)) * s.dx, yc + (j - 0.5 * double(ny - 1)) * s.dy, lat, lon);
    };
    const std::size_t cells = nz * ny * nx, w = (nz + 1) * ny * nx;
    std::vector<float> P(nt * cells, 0.0f), PB(nt * cells), T(nt * cells, 0.0f), PH(nt * w, 0.0f), PHB(nt * w),
        QC(nt * cells, 0.0f), lat(nt * ny * nx), lon(nt * ny * nx), m(ny * nx), u(ny * (nx + 1)),
        v((ny + 1) * nx), my(ny * nx);
    for (std::size_t c = 0; c < nt * w; ++c)
        PHB[c] = float(9.81 * (500.0 + 1000.0 * double((c / (ny * nx)) % (nz + 1))));
    for (std::size_t c = 0; c < nt * cells; ++c)
    {
        PB[c] = float(90000.0 - 10000.0 * double((c / (ny * nx)) % nz));
        if ((c / (ny * nx)) % nz == 0 && c % 3 == 0)
            QC[c] = 5e-4f;
    }
    for (std::size_t k = 0; k < nt; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
            {
                double la, lo;
                at(double(i), double(j), s.driftPerStep * double(k), la, lo);
                lat[(k * ny + j) * nx + i] = float(la);
                lon[(k * ny + j) * nx + i] = float(lo);
                if (k == 0)
                {
                    m[j * nx + i] = float(p.mapFactor(la, false));
                    my[j * nx + i] = float(p.mapFactor(la, true));
                }
            }
    for (std::size_t j = 0; j < ny; ++j)
        for (std::size_t i = 0; i <= nx; ++i)
        {
            double la, lo;
            at(double(i) - 0.5, double(j), 0.0, la, lo);
            u[j * (nx + 1) + i] = float(p.mapFactor(la, false));
        }
    for (std::size_t j = 0; j <= ny; ++j)
        for (std::size_t i = 0; i < nx; ++i)
        {
            double la, lo;
            at(double(i), double(j) - 0.5, 0.0, la, lo);
            v[j * nx + i] = float(p.mapFactor(la, true));
        }
    nc_put_var_float(id, vP, P.data());
    nc_put_var_float(id, vPB, PB.data());
    nc_put_var_float(id, vT, T.data());
    nc_put_var_float(id, vPH, PH.data());
    nc_put_var_float(id, vPHB, PHB.data());
    nc_put_var_float(id, vQC, QC.data());
    nc_put_var_float(id, vLat, lat.data()); // a 2-D XLAT takes the first step's
    nc_put_var_float(id, vLon, lon.data());
    if (vM >= 0)
        nc_put_var_float(id, vM, m.data());
    if (vU >= 0)
        nc_put_var_float(id, vU, u.data());
    if (vV >= 0)
        nc_put_var_float(id, vV, v.data());
    if (vMY >= 0)
        nc_put_var_float(id, vMY, my.data());
    nc_close(id);
    return path;
}

// XLAT/XLONG of a file written here (step 0).
void readLatLon(const std::string& path, std::size_t count, std::vector<float>& lat, std::vector<float>& lon)
{
    int id = -1, var = -1;
    ASSERT_EQ(nc_open(path.c_str(), NC_NOWRITE, &id), NC_NOERR);
    std::vector<float> all;
    for (int k = 0; k < 2; ++k)
    {
        ASSERT_EQ(nc_inq_varid(id, k == 0 ? "XLAT" : "XLONG", &var), NC_NOERR);
        int ndims = 0, dims[3];
        nc_inq_varndims(id, var, &ndims);
        nc_inq_vardimid(id, var, dims);
        std::size_t total = 1;
        for (int d = 0; d < ndims; ++d)
        {
            std::size_t len = 0;
            nc_inq_dimlen(id, dims[d], &len);
            total *= len;
        }
        all.resize(total);
        ASSERT_EQ(nc_get_var_float(id, var, all.data()), NC_NOERR);
        (k == 0 ? lat : lon).assign(all.begin(), all.begin() + std::ptrdiff_t(count));
    }
    nc_close(id);
}

// Reads a synthetic file and checks its placement against its great circles; returns the worst
// cell-centre distance error, and the old one (DX x cells) in oldError.
double checkPlacement(const std::string& path, const SyntheticGrid& s, double& oldError, GeoReference& geo)
{
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(path, WrfOptions(), report, error);
    EXPECT_TRUE(v.valid()) << error;
    if (!v.valid())
        return 1.0;
    geo = v->getGeoReference();
    EXPECT_TRUE(geo.valid);
    EXPECT_EQ(geo.projectionCode, s.mapProj);
    EXPECT_EQ(report.geo.projection, geo.projection);
    EXPECT_DOUBLE_EQ(geo.gridDx, double(s.dx));
    EXPECT_DOUBLE_EQ(geo.trueLatitude1, double(float(s.projection.truelat1)));
    EXPECT_DOUBLE_EQ(geo.standardLongitude, double(float(s.projection.standLon)));
    EXPECT_NEAR(geo.originLatitude, s.cenLat, 2e-4);
    EXPECT_NEAR(geo.originLongitude, s.cenLon, 2e-4);
    std::vector<float> lat, lon;
    readLatLon(path, std::size_t(s.nx * s.ny), lat, lon);
    const VolumeGrid& g = v->getGrid();
    EXPECT_EQ(g.nx, s.nx);
    EXPECT_EQ(g.ny, s.ny);
    // The frame is centred on the grid.
    EXPECT_NEAR(g.origin.x(), -0.5 * g.nx * g.dx, 1e-6);
    EXPECT_NEAR(g.origin.y(), -0.5 * g.ny * g.dy, 1e-6);
    oldError = worstDistanceError(lat, lon, s.nx, s.ny, s.dx, s.dy);
    return worstDistanceError(lat, lon, s.nx, s.ny, g.dx, g.dy);
}

/** checkPlacement on a synthetic domain written to file: printed, within 0.5 %, and the old
 *  DX x cells placement at least minOldError off (what the test would have caught). */
void expectPlacedWithin(const char* what, const char* file, const SyntheticGrid& s, double minOldError,
                        GeoReference& geo)
{
    double oldError = 0.0;
    const double worst = checkPlacement(makeProjectedWrf(file, s), s, oldError, geo);
    std::printf("[ wrf      ] %s: worst cell-centre distance error %.4f %% (DX x cells: %.3f %%), %s\n", what,
                100.0 * worst, 100.0 * oldError, geo.summary().c_str());
    EXPECT_LT(worst, 0.005) << what;
    EXPECT_GT(oldError, minOldError) << what << ": DX x cells is off by the map factor";
}
} // namespace

TEST(WrfPlacement, TheLambertSampleMatchesItsGreatCircles)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf << " (tests/data)";
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    const GeoReference& geo = v->getGeoReference();
    ASSERT_TRUE(geo.valid);
    EXPECT_EQ(geo.projectionCode, 1);
    EXPECT_EQ(geo.projection, "Lambert conformal");
    EXPECT_DOUBLE_EQ(geo.trueLatitude1, 30.0);
    EXPECT_DOUBLE_EQ(geo.trueLatitude2, 35.0);
    EXPECT_DOUBLE_EQ(geo.standardLongitude, 87.0);
    EXPECT_DOUBLE_EQ(geo.centreLatitude, 30.0);
    EXPECT_DOUBLE_EQ(geo.centreLongitude, 87.0);
    EXPECT_DOUBLE_EQ(geo.moadCentreLatitude, 30.0);
    EXPECT_DOUBLE_EQ(geo.gridDx, 30000.0);
    EXPECT_DOUBLE_EQ(geo.gridDy, 30000.0);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_UX, MAPFAC_VY");
    EXPECT_EQ(report.geo.summary(), geo.summary());
    EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();

    const std::vector<float> lat = readDirect("XLAT", 0, 80), lon = readDirect("XLONG", 0, 80);
    // The frame's origin is the grid's centre: between the four central mass points (columns 4
    // and 5, rows 3 and 4), on STAND_LON, so the rows run east.
    const double midLat = 0.25 * (lat[3 * 10 + 4] + lat[3 * 10 + 5] + lat[4 * 10 + 4] + lat[4 * 10 + 5]);
    const double midLon = 0.25 * (lon[3 * 10 + 4] + lon[3 * 10 + 5] + lon[4 * 10 + 4] + lon[4 * 10 + 5]);
    EXPECT_NEAR(geo.originLatitude, midLat, 1e-3);
    EXPECT_NEAR(geo.originLongitude, midLon, 1e-3);
    EXPECT_NEAR(geo.originLongitude, 87.0, 1e-3);
    EXPECT_NEAR(geo.gridRotation, 0.0, 0.01);
    EXPECT_NEAR(report.centreLatitude, geo.originLatitude, 1e-12);

    const VolumeGrid& g = v->getGrid();
    EXPECT_NEAR(g.dx, 30000.0 / geo.meanMapFactorX, 1e-6);
    // The domain (29..31 N) straddles the first true latitude: m a little below 1 north of it.
    EXPECT_LT(geo.minMapFactor, 1.0);
    EXPECT_GT(geo.maxMapFactor, 1.0);
    EXPECT_LT(geo.maxMapFactor - geo.minMapFactor, 0.002);
    const double worst = worstDistanceError(lat, lon, 10, 8, g.dx, g.dy);
    const double old = worstDistanceError(lat, lon, 10, 8, 30000.0, 30000.0);
    std::printf("[ wrf      ] Lambert sample: worst cell-centre distance error %.4f %% (DX x cells: %.4f %%), "
                "cells %.1f x %.1f m, %s\n",
                100.0 * worst, 100.0 * old, g.dx, g.dy, geo.summary().c_str());
    EXPECT_LT(worst, 0.005);
    EXPECT_LE(worst, old);

    // Every step of the sequence carries it.
    osg::ref_ptr<CloudVolumeSequence> seq = readWrfSequence(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(seq.valid()) << error;
    for (unsigned t = 0; t < seq->getNumSteps(); ++t)
        EXPECT_EQ(seq->getStep(t)->getGeoReference().summary(), geo.summary());
    EXPECT_EQ(seq->atStep(0.5)->getGeoReference().summary(), geo.summary());
}

TEST(WrfPlacement, MercatorFarFromItsTrueLatitude)
{
    // True at the equator, the domain at 24.5 N: map factors 1.095..1.103. 24 x 6 cells of 20 km
    // on the plane are 438 km x 91 km on the Earth.
    SyntheticGrid s;
    GeoReference geo;
    expectPlacedWithin("Mercator", "mercator.nc", s, 0.05, geo);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_U, MAPFAC_V");
    EXPECT_NEAR(geo.gridRotation, 0.0, 0.01);
    EXPECT_GT(geo.minMapFactor, 1.09);
    EXPECT_LT(geo.maxMapFactor, 1.11);
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/mercator.nc", WrfOptions(),
                                          report, error);
    ASSERT_TRUE(v.valid()) << error;
    const double extent = v->getGrid().nx * v->getGrid().dx;
    EXPECT_GT(std::fabs(extent / (24 * 20000.0) - 1.0), 0.05) << "the extent is DX x cells";
    EXPECT_TRUE(report.warnings.empty());

    // MAPFAC_M alone, and none (the formulas at XLAT): the same spacing.
    for (SyntheticGrid::Factors f : {SyntheticGrid::M, SyntheticGrid::NO_FACTORS})
    {
        SyntheticGrid t = s;
        t.factors = f;
        GeoReference other;
        double old2 = 0.0;
        EXPECT_LT(checkPlacement(makeProjectedWrf("mercator_factors.nc", t), t, old2, other), 0.005);
        EXPECT_NEAR(other.meanMapFactorX, geo.meanMapFactorX, 2e-4);
        EXPECT_NEAR(other.meanMapFactorY, geo.meanMapFactorY, 2e-4);
        EXPECT_EQ(other.scaleSource, f == SyntheticGrid::M ? "MAPFAC_M" : "formulas at XLAT");
    }

    // A domain four times taller spans map factors 1.08..1.12: no regular grid holds that within
    // 0.5 %, and the report says so.
    SyntheticGrid tall = s;
    tall.ny = 24;
    tall.cenLat = 24.0;
    GeoReference tallGeo;
    double tallOld = 0.0;
    const double tallWorst = checkPlacement(makeProjectedWrf("mercator_tall.nc", tall), tall, tallOld, tallGeo);
    EXPECT_GT(tallGeo.spacingError, 0.005);
    EXPECT_LT(tallGeo.minMapFactor, 1.085);
    EXPECT_GT(tallGeo.maxMapFactor, 1.11);
    EXPECT_LT(tallWorst, 1.1 * tallGeo.spacingError);
    EXPECT_LT(tallWorst, tallOld);
    v = readWrf(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/mercator_tall.nc", WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_NE(report.warnings[0].find("regular grid"), std::string::npos) << report.warnings[0];
}

TEST(WrfPlacement, PolarStereographic)
{
    // True at 60 N, the domain at 75 N and 25 degrees east of STAND_LON: map factors about 0.95,
    // and the rows turned 25 degrees from east.
    SyntheticGrid s;
    s.mapProj = 2;
    s.projection.code = 2;
    s.projection.truelat1 = 60.0;
    s.projection.standLon = -45.0;
    s.cenLat = 75.0;
    s.cenLon = -20.0;
    s.nx = 12;
    s.ny = 10;
    s.dx = s.dy = 25000.0f;
    s.factors = SyntheticGrid::M;
    GeoReference geo;
    expectPlacedWithin("polar stereographic", "polar.nc", s, 0.04, geo);
    EXPECT_EQ(geo.projection, "polar stereographic");
    EXPECT_LT(geo.maxMapFactor, 0.96);
    // +x is east turned clockwise by the meridians' convergence, lambda - lambda0.
    EXPECT_NEAR(geo.gridRotation, -(s.cenLon - s.projection.standLon), 0.01);
    // Without map factors: the formulas give the same.
    SyntheticGrid bare = s;
    bare.factors = SyntheticGrid::NO_FACTORS;
    GeoReference bareGeo;
    double old2 = 0.0;
    EXPECT_LT(checkPlacement(makeProjectedWrf("polar_bare.nc", bare), bare, old2, bareGeo), 0.005);
    EXPECT_NEAR(bareGeo.meanMapFactorX, geo.meanMapFactorX, 2e-4);
    EXPECT_EQ(bareGeo.scaleSource, "formulas at XLAT");
}

TEST(WrfPlacement, LatitudeLongitude)
{
    // 0.1 degree cells (DX at the equator) at 35 N: the columns are cos(35) DX apart.
    SyntheticGrid s;
    s.mapProj = 6;
    s.projection.code = 6;
    s.projection.truelat1 = 0.0;
    s.projection.standLon = 0.0;
    s.cenLat = 35.0;
    s.cenLon = 10.0;
    s.nx = 20;
    s.ny = 6;
    s.dx = s.dy = float(0.1 * kRad * kEarth);
    s.factors = SyntheticGrid::MX_MY;
    GeoReference geo;
    expectPlacedWithin("latitude-longitude", "latlon.nc", s, 0.15, geo);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_MX, MAPFAC_MY");
    EXPECT_NEAR(geo.meanMapFactorY, 1.0, 1e-6);
    EXPECT_NEAR(1.0 / geo.meanMapFactorX, std::cos(35.0 * kRad), 1e-3);
    SyntheticGrid bare = s;
    bare.factors = SyntheticGrid::NO_FACTORS;
    GeoReference bareGeo;
    double old2 = 0.0;
    EXPECT_LT(checkPlacement(makeProjectedWrf("latlon_bare.nc", bare), bare, old2, bareGeo), 0.005);
    EXPECT_NEAR(bareGeo.meanMapFactorX, geo.meanMapFactorX, 2e-4);
}

TEST(WrfPlacement, BadProjectionsGiveClearErrors)
{
    SyntheticGrid s;
    s.mapProj = 4;
    WrfReport report;
    std::string error;
    const std::string unknown = makeProjectedWrf("map_proj_4.nc", s);
    EXPECT_FALSE(readWrf(unknown, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("map_proj_4.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("MAP_PROJ 4 is not a projection"), std::string::npos) << error;
    EXPECT_FALSE(readWrfSequence(unknown, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("MAP_PROJ 4"), std::string::npos) << error;

    // Mercator true at the pole, and a map factor of 0.
    s.mapProj = 3;
    s.projection.truelat1 = 90.0;
    EXPECT_FALSE(readWrf(makeProjectedWrf("mercator_pole.nc", s), WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("TRUELAT1"), std::string::npos) << error;
    s.projection.truelat1 = 0.0;
    const std::string zero = makeProjectedWrf("mapfac_zero.nc", s);
    {
        int id = -1, var = -1;
        ASSERT_EQ(nc_open(zero.c_str(), NC_WRITE, &id), NC_NOERR);
        ASSERT_EQ(nc_inq_varid(id, "MAPFAC_U", &var), NC_NOERR);
        const std::size_t at[2] = {2, 3};
        const float value = 0.0f;
        nc_put_var1_float(id, var, at, &value);
        nc_close(id);
    }
    EXPECT_FALSE(readWrf(zero, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("MAPFAC_U = 0"), std::string::npos) << error;
    EXPECT_NE(error.find("not a map factor"), std::string::npos) << error;

    // No MAP_PROJ at all (the quirks file): DX and DY as given, not georeferenced, with a warning.
    const std::string plain = makeSyntheticWrf("synthetic_wrf_no_proj.nc");
    osg::ref_ptr<CloudVolume> v = readWrf(plain, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    EXPECT_FALSE(v->getGeoReference().valid);
    EXPECT_DOUBLE_EQ(v->getGrid().dx, 3000.0);
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_NE(report.warnings[0].find("no MAP_PROJ"), std::string::npos) << report.warnings[0];
}

TEST(WrfSequence, AMovingNestIsRefused)
{
    // XLAT/XLONG with Time, the domain moving 5 km east a step (a quarter of a 20 km cell).
    SyntheticGrid s;
    s.steps = 3;
    s.latLonInTime = true;
    s.driftPerStep = 5000.0;
    const std::string moving = makeProjectedWrf("moving_nest.nc", s);
    WrfReport report;
    std::string error;
    EXPECT_FALSE(readWrfSequence(moving, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("moving_nest.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("moving nest"), std::string::npos) << error;
    EXPECT_NE(error.find("at step 1"), std::string::npos) << error;
    // Each step alone is placed where it is.
    WrfOptions o;
    o.timeStep = 2;
    osg::ref_ptr<CloudVolume> late = readWrf(moving, o, report, error);
    ASSERT_TRUE(late.valid()) << error;
    osg::ref_ptr<CloudVolume> first = readWrf(moving, WrfOptions(), report, error);
    ASSERT_TRUE(first.valid()) << error;
    const GeoReference &a = first->getGeoReference(), &b = late->getGeoReference();
    const double moved = greatCircle(a.originLatitude, a.originLongitude, b.originLatitude, b.originLongitude);
    EXPECT_NEAR(moved, 2.0 * 5000.0 / a.meanMapFactorX, 50.0);
    // XLAT/XLONG with Time that stay put are a fixed domain.
    s.driftPerStep = 0.0;
    osg::ref_ptr<CloudVolumeSequence> fixed =
        readWrfSequence(makeProjectedWrf("fixed_in_time.nc", s), WrfOptions(), report, error);
    ASSERT_TRUE(fixed.valid()) << error;
    EXPECT_EQ(fixed->getNumSteps(), 3u);
}

TEST(WrfReader, ATruncatedNetcdf4FileSaysSo)
{
    ASSERT_TRUE(haveFile(kWrf)) << kWrf;
    std::ifstream in(kWrf, std::ios::binary | std::ios::ate);
    const std::streamsize size = in.tellg();
    std::vector<char> half(std::size_t(size / 2));
    in.seekg(0);
    in.read(half.data(), std::streamsize(half.size()));
    const std::string cut = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/wrf_half.nc";
    std::ofstream(cut, std::ios::binary).write(half.data(), std::streamsize(half.size()));
    WrfReport report;
    std::string error;
    EXPECT_FALSE(readWrf(cut, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("wrf_half.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("truncated"), std::string::npos) << error;
    EXPECT_NE(error.find(std::to_string(size)), std::string::npos) << "the length it should have: " << error;
    std::printf("[ wrf      ] %s\n", error.c_str());
    EXPECT_FALSE(readWrfSequence(cut, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("truncated"), std::string::npos) << error;
}
