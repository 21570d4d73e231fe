// The WRF reader on the real file in tests/data (WRF V3.3.1, Thompson microphysics, 4 time
// steps, XLAT/XLONG/HGT without a Time dimension) and on broken inputs made here.
//
// The placement on the Earth and the moving nest: test_wrf_placement.cpp; helpers in
// support/WrfTestUtil.h.
#include "support/WrfTestUtil.h"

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

// The ground under the clouds (WrfReport::surfaceHeight): the file's HGT at every column, the
// model's own surface where HGT is missing or broken, counted and said.
TEST(WrfReader, TheGroundUnderEveryColumnIsTheFilesHgt)
{
    ASSERT_TRUE(haveFile(kWrf)) << kWrf;
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    const std::size_t columns = std::size_t(v->getGrid().nx) * std::size_t(v->getGrid().ny);
    const std::vector<float> hgt = readDirect("HGT", 0, columns);
    // The whole staggered field of step 0 (readDirect reads all of it); level 0 comes first.
    const std::size_t staggered = std::size_t(report.bottomTop + 1) * columns;
    const std::vector<float> phb = readDirect("PHB", 0, staggered), ph = readDirect("PH", 0, staggered);
    ASSERT_EQ(report.surfaceHeight.size(), columns);
    EXPECT_EQ(report.surfaceFromModel, 0u);
    EXPECT_EQ(report.surfaceHeight, hgt);
    float lowest = 1e9f, highest = -1e9f;
    for (std::size_t c = 0; c < columns; ++c)
    {
        // The model's surface is its terrain: the lowest w level's geopotential height.
        EXPECT_NEAR(report.surfaceHeight[c], (double(ph[c]) + double(phb[c])) / 9.81, 5.0) << c;
        lowest = std::min(lowest, report.surfaceHeight[c]);
        highest = std::max(highest, report.surfaceHeight[c]);
    }
    std::printf("[ wrf      ] HGT %.0f..%.0f m over %zu columns; grid from %.0f m\n", lowest, highest,
                columns, v->getGrid().origin.z() + v->getGrid().zLevels.front());
    EXPECT_GT(highest - lowest, 100.0f) << "the Tibetan sample has relief";
    // The grid starts at the lowest ground.
    EXPECT_NEAR(v->getGrid().origin.z() + v->getGrid().zLevels.front(), lowest, 5.0);

    // A sequence gives its first step's ground.
    WrfReport sequenceReport;
    osg::ref_ptr<CloudVolumeSequence> sequence = readWrfSequence(kWrf, WrfOptions(), sequenceReport, error);
    ASSERT_TRUE(sequence.valid()) << error;
    EXPECT_EQ(sequenceReport.surfaceHeight, hgt);

    // Without HGT: the model's surface, every column counted.
    const std::string plain = makeSyntheticWrf("wrf_no_hgt.nc");
    ASSERT_TRUE(readWrf(plain, WrfOptions(), report, error).valid()) << error;
    EXPECT_EQ(report.surfaceHeight, std::vector<float>(6, 1000.0f));
    EXPECT_EQ(report.surfaceFromModel, 6u);
    EXPECT_NE(std::find(report.missing.begin(), report.missing.end(), "HGT"), report.missing.end());

    // A NaN and 20 km stand in from the model, counted and warned of; the rest is HGT's.
    const std::string broken = makeSyntheticWrf("wrf_broken_hgt.nc", true);
    ASSERT_TRUE(readWrf(broken, WrfOptions(), report, error).valid()) << error;
    EXPECT_EQ(report.surfaceHeight,
              (std::vector<float>{1234.0f, 1000.0f, 1000.0f, 1000.0f, 1000.0f, 1000.0f}));
    EXPECT_EQ(report.surfaceFromModel, 2u);
    ASSERT_FALSE(report.warnings.empty());
    EXPECT_NE(report.warnings.back().find("HGT: 2 of 6"), std::string::npos) << report.warnings.back();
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
        EXPECT_NE(std::find(report.missing.begin(), report.missing.end(), missing), report.missing.end())
            << missing;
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
    auto share = [](const CloudVolume& v, std::size_t cell)
    {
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
    auto write = [](const std::string& name, const std::vector<unsigned char>& bytes)
    {
        const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
        std::ofstream(path, std::ios::binary)
            .write(reinterpret_cast<const char*>(bytes.data()), std::streamsize(bytes.size()));
        return path;
    };
    const std::vector<unsigned char> attribute = {
        'C', 'D', 'F', 1,    0,    0,    0,    0,     // numrecs
        0,   0,   0,   0,    0,    0,    0,    0,     // no dimensions
        0,   0,   0,   0x0C, 0,    0,    0,    1,     // one global attribute
        0,   0,   0,   1,    'A',  0,    0,    0,     // named A
        0,   0,   0,   2,    0x7F, 0xFF, 0xFF, 0xFF}; // NC_CHAR x 2^31-1
    WrfReport report;
    std::string error;
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_FALSE(readWrf(write("huge_attribute.nc", attribute), WrfOptions(), report, error).valid());
    const double ms =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_NE(error.find("corrupt netCDF header at byte 40"), std::string::npos) << error;
    EXPECT_NE(error.find("2147483647"), std::string::npos) << error;
    EXPECT_LT(ms, 1000.0) << "the header should be refused before anything is allocated";
    const std::vector<unsigned char> dims = {'C', 'D',  'F',  1, 0, 0, 0, 0, 0, 0,
                                             0,   0x0A, 0x40, 0, 0, 0, 0, 0, 0, 0};
    EXPECT_FALSE(readWrf(write("huge_dimensions.nc", dims), WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("corrupt netCDF header"), std::string::npos) << error;
    // The real file's header is sound.
    EXPECT_TRUE(readWrf(kWrf, WrfOptions(), report, error).valid()) << error;
}

// ---------------------------------------------------------------------------------------------
// Placement on the Earth: cell-centre distances against great circles of XLAT/XLONG.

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
