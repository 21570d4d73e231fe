// The CloudVolume tests, continued from test_cloudvolume.cpp.
#include "support/CloudVolumeTestUtil.h"

TEST(CloudVolume, RepairExtinction)
{
    CloudVolume::Fields f = makeFields(validGrid(), [](std::size_t) { return 0.0f; });
    f.extinction = {0.5f, kNaNf, kInff, -kInff, -0.25f, 0.0f, -0.0f, 2.0f};
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.nonFiniteExtinction, 3u);
    EXPECT_EQ(report.negativeExtinction, 1u); // -0 is not negative
    EXPECT_EQ(report.repaired(), 4u);
    const std::vector<float> expected = {0.5f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 2.0f};
    EXPECT_EQ(v->getExtinction(), expected);
    EXPECT_EQ(v->getMaxExtinction(), 2.0f);
    EXPECT_EQ(v->getReport().nonFiniteExtinction, 3u);
    EXPECT_TRUE(contains(report.summary(), "repaired 4 values")) << report.summary();
    EXPECT_EQ(report.summary().find('\n'), std::string::npos);
    // The repaired volume is usable: finite depth through the former Inf.
    EXPECT_TRUE(std::isfinite(v->opticalDepth(osg::Vec3d(-1, -1, -1), osg::Vec3d(3, 3, 3))));
}

TEST(CloudVolume, RejectExtinction)
{
    CloudVolume::Fields f = makeFields(validGrid(), [](std::size_t) { return 0.1f; });
    f.extinction[5] = kNaNf; // cell (1, 0, 1)
    f.extinction[6] = -3.0f;
    CloudVolume::Report report;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_FALSE(report.ok());
    EXPECT_TRUE(contains(report.error, "extinction")) << report.error;
    EXPECT_TRUE(contains(report.error, "(1, 0, 1)")) << report.error;
    EXPECT_TRUE(contains(report.error, "nan")) << report.error;
    EXPECT_TRUE(contains(report.error, "2 bad extinction values")) << report.error;
    EXPECT_EQ(report.repaired(), 0u); // nothing was replaced
    EXPECT_TRUE(contains(report.summary(), report.error));

    f.extinction[5] = 0.1f; // now the first bad one is the negative value in cell (0, 1, 1)
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "(0, 1, 1) = -3 is negative")) << report.error;

    f.extinction[6] = -kInff;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "-inf")) << report.error;
}

TEST(CloudVolume, RepairAlbedo)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.albedo = {0.5f, kNaNf, 1.5f, -0.2f, 0.9f, kInff, 1.0f, 0.0f};
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.nonFiniteAlbedo, 2u);
    EXPECT_EQ(report.albedoOutOfRange, 2u);
    EXPECT_EQ(report.repaired(), 4u);
    // The finite albedos, clamped: 0.5, 1, 0, 0.9, 1, 0; their mean fills the non-finite ones.
    const float mean = float((0.5 + 1.0 + 0.0 + double(0.9f) + 1.0 + 0.0) / 6.0);
    const std::vector<float>& a = v->getAlbedo();
    ASSERT_EQ(a.size(), 8u);
    EXPECT_EQ(a[0], 0.5f);
    EXPECT_FLOAT_EQ(a[1], mean);
    EXPECT_EQ(a[2], 1.0f);
    EXPECT_EQ(a[3], 0.0f);
    EXPECT_EQ(a[4], 0.9f);
    EXPECT_FLOAT_EQ(a[5], mean);
    EXPECT_EQ(a[6], 1.0f);
    EXPECT_EQ(a[7], 0.0f);
}

TEST(CloudVolume, RepairAlbedoWithoutAnyFiniteValueUsesOne)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.albedo.assign(8, kNaNf);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.nonFiniteAlbedo, 8u);
    EXPECT_EQ(v->getAlbedo(), std::vector<float>(8, 1.0f));
}

TEST(CloudVolume, BroadcastAlbedo)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.albedo = {0.8f};
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(v->getAlbedo(), std::vector<float>(8, 0.8f));

    f.albedo = {kNaNf};
    v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.nonFiniteAlbedo, 1u); // one value replaced
    EXPECT_EQ(v->getAlbedo(), std::vector<float>(8, 1.0f));

    f.albedo = {1.5f};
    v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.albedoOutOfRange, 1u);
    EXPECT_EQ(v->getAlbedo(), std::vector<float>(8, 1.0f));

    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "albedo (one value for every cell) = 1.5 is not in [0, 1]"))
        << report.error;
}

TEST(CloudVolume, RejectAlbedo)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.albedo.assign(8, 0.9f);
    f.albedo[2] = 1.5f; // cell (0, 1, 0)
    f.albedo[7] = kNaNf;
    CloudVolume::Report report;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "albedo at cell (0, 1, 0) = 1.5 is not in [0, 1]")) << report.error;
    f.albedo[2] = 0.9f;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "albedo at cell (1, 1, 1) = nan is not finite")) << report.error;
}

TEST(CloudVolume, RepairPhaseWeights)
{
    CloudVolume::Fields f = makeFields(VolumeGrid::uniform(5, 1, 1, osg::Vec3d(), osg::Vec3d(1, 1, 1)),
                                       [](std::size_t) { return 0.1f; });
    f.extinction[3] = 0.0f;
    f.lobes = PhaseLobes::rayleighSchlick(0.8);
    f.phaseWeights = {0.3f,  0.7f,  // fine
                      -1.0f, 0.5f,  // one bad
                      kNaNf, kInff, // both bad: no weight left, extinction > 0
                      0.0f,  0.0f,  // no weight, but no extinction either: not counted
                      0.0f,  0.0f}; // no weight, extinction > 0: counted, not an error
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.badPhaseWeight, 3u);
    EXPECT_EQ(report.zeroPhaseWeights, 2u);
    EXPECT_EQ(report.repaired(), 3u);
    const std::vector<float> expected = {0.3f, 0.7f, 0.0f, 0.5f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f, 0.0f};
    EXPECT_EQ(v->getPhaseWeights(), expected);
    EXPECT_DOUBLE_EQ(optics::phaseMixture(v->phaseMixture(2, 0, 0), -0.4), optics::phaseIsotropic());

    // Zero weights alone are no error, even under REJECT.
    f.phaseWeights[2] = 1.0f;
    f.phaseWeights[4] = 0.0f;
    f.phaseWeights[5] = 0.0f;
    v = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(report.zeroPhaseWeights, 2u);
    EXPECT_EQ(report.repaired(), 0u);
}

TEST(CloudVolume, RejectPhaseWeights)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.lobes = PhaseLobes::rayleighSchlick(0.8);
    f.phaseWeights.assign(16, 0.5f);
    f.phaseWeights[2 * 3 + 1] = -0.5f; // cell 3 = (1, 1, 0), lobe 1
    CloudVolume::Report report;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "phaseWeights at cell (1, 1, 0), lobe 1 = -0.5 is negative"))
        << report.error;
    f.phaseWeights[2 * 3 + 1] = kNaNf;
    EXPECT_FALSE(CloudVolume::create(f, CloudVolume::REJECT, report).valid());
    EXPECT_TRUE(contains(report.error, "is not finite")) << report.error;
}

TEST(CloudVolume, EmptyPhaseWeightsMeanOnePerLobe)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.lobes = PhaseLobes::rayleighSchlick(0.8);
    osg::ref_ptr<CloudVolume> v = makeVolume(f);
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getPhaseWeights(), std::vector<float>(16, 1.0f));
    EXPECT_EQ(v->getReport().zeroPhaseWeights, 0u);
}

TEST(CloudVolume, GeometryAndSizeErrorsRejectedUnderBothPolicies)
{
    struct Case
    {
        const char* name;
        std::function<void(CloudVolume::Fields&)> spoil;
        const char* message;
    };
    const Case cases[] = {
        {"dx = 0", [](CloudVolume::Fields& f) { f.grid.dx = 0.0; }, "dx = 0 m is not in [1e-06, 1e+09] m"},
        {"dx = NaN", [](CloudVolume::Fields& f) { f.grid.dx = kNaN; }, "dx = nan m"},
        {"dx = -1", [](CloudVolume::Fields& f) { f.grid.dx = -1.0; }, "dx = -1 m is not in [1e-06, 1e+09] m"},
        {"dy = 1e10", [](CloudVolume::Fields& f) { f.grid.dy = 1e10; }, "dy = 1e+10 m"},
        {"dy = Inf", [](CloudVolume::Fields& f) { f.grid.dy = kInf; }, "dy = inf m"},
        {"origin NaN", [](CloudVolume::Fields& f) { f.grid.origin.y() = kNaN; }, "origin = (0, nan, 0) m"},
        {"nx < 0", [](CloudVolume::Fields& f) { f.grid.nx = -2; }, "nx = -2 is negative"},
        {"nz < 0", [](CloudVolume::Fields& f) { f.grid.nz = -1; }, "nz = -1 is negative"},
        {"2^40 cells",
         [](CloudVolume::Fields& f)
         {
             f.grid.nx = 1 << 20;
             f.grid.ny = 1 << 20;
             f.grid.nz = 1;
             f.grid.zLevels = {0.0, 1.0};
         },
         "1048576 x 1048576 x 1 = 1099511627776 cells exceeds the limit of 2147483648 cells"},
        {"size_t overflow",
         [](CloudVolume::Fields& f)
         {
             f.grid.nx = f.grid.ny = f.grid.nz = std::numeric_limits<int>::max();
             f.grid.zLevels.clear();
         },
         "cells exceeds the limit"},
        {"levels equal",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, 1.0, 1.0};
         },
         "zLevels[2] = 1 m is not above zLevels[1] = 1 m"},
        {"levels decreasing",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, 2.0, 1.0};
         },
         "zLevels[2] = 1 m is not above zLevels[1] = 2 m"},
        {"level NaN",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, kNaN, 2.0};
         },
         "zLevels[1] = nan m"},
        {"level too thin",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, 1.0, 1.0 + 1e-9};
         },
         "level 1 thickness"},
        {"level too thick",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, 1.0, 2e9};
         },
         "level 1 thickness"},
        {"too few levels",
         [](CloudVolume::Fields& f) {
             f.grid.zLevels = {0.0, 1.0};
         },
         "zLevels has 2 values, expected nz + 1 = 3"},
        {"no levels", [](CloudVolume::Fields& f) { f.grid.zLevels.clear(); }, "zLevels has 0 values"},
        {"extinction size", [](CloudVolume::Fields& f) { f.extinction.resize(7); },
         "extinction has 7 values, the grid has 8 cells"},
        {"albedo empty", [](CloudVolume::Fields& f) { f.albedo.clear(); },
         "albedo has 0 values, expected 1 or 8"},
        {"albedo size", [](CloudVolume::Fields& f) { f.albedo.assign(2, 0.5f); }, "albedo has 2 values"},
        {"weights size",
         [](CloudVolume::Fields& f)
         {
             f.lobes = PhaseLobes::rayleighSchlick(0.5);
             f.phaseWeights.assign(8, 1.0f);
         },
         "phaseWeights has 8 values, expected 0 or 16 (2 lobes x 8 cells)"},
        {"weights without lobes", [](CloudVolume::Fields& f) { f.phaseWeights.assign(8, 1.0f); },
         "phaseWeights has 8 values"},
        {"lobe count", [](CloudVolume::Fields& f) { f.lobes.count = 5; },
         "PhaseLobes: count = 5 is not in [0, 4]"},
        {"lobe kind", [](CloudVolume::Fields& f) { f.lobes = PhaseLobes::single(9); },
         "PhaseLobes: kind[0] = 9"},
        {"lobe param NaN",
         [](CloudVolume::Fields& f)
         {
             f.lobes = PhaseLobes::rayleighSchlick(0.5);
             f.lobes.param[1] = kNaN;
         },
         "PhaseLobes: param[1] = nan is not finite"},
        {"lobe param 1.5", [](CloudVolume::Fields& f) { f.lobes = PhaseLobes::single(2, 1.5); },
         "PhaseLobes: param[0] = 1.5 is not in [-1, 1]"},
    };
    for (const Case& c : cases)
        for (CloudVolume::RepairPolicy policy : {CloudVolume::REPAIR, CloudVolume::REJECT})
        {
            CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
            c.spoil(f);
            CloudVolume::Report report;
            EXPECT_FALSE(CloudVolume::create(f, policy, report).valid()) << c.name;
            EXPECT_TRUE(contains(report.error, c.message))
                << c.name << ": got \"" << report.error << "\", expected it to contain \"" << c.message
                << "\"";
            EXPECT_EQ(report.repaired(), 0u) << c.name;
        }
    // The spoilers are not all no-ops: the unspoilt fields are accepted.
    CloudVolume::Report report;
    EXPECT_TRUE(
        CloudVolume::create(makeFields(validGrid(), distinctSigma), CloudVolume::REJECT, report).valid());
}

TEST(CloudVolume, ReportSummaryIsOneLine)
{
    CloudVolume::Report r;
    r.nonFiniteExtinction = 2;
    r.albedoOutOfRange = 3;
    r.zeroPhaseWeights = 4;
    EXPECT_EQ(r.repaired(), 5u);
    const std::string s = r.summary();
    EXPECT_TRUE(contains(s, "repaired 5 values")) << s;
    EXPECT_TRUE(contains(s, "2 non-finite extinction")) << s;
    EXPECT_TRUE(contains(s, "3 albedo outside [0, 1]")) << s;
    EXPECT_TRUE(contains(s, "4 cells")) << s;
    EXPECT_EQ(s.find('\n'), std::string::npos);
    r.error = "VolumeGrid: dx = 0 m is not in [1e-06, 1e+09] m";
    EXPECT_TRUE(contains(r.summary(), r.error));
}

TEST(CloudVolume, CoarseningKeepsTheOpticalMassAlbedoAndLobeShares)
{
    // 5 x 3 x 4 cells on non-uniform levels, coarsened 2 x 2 x 3: partial blocks on every axis.
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(5, 3, 4, osg::Vec3d(10.0, -20.0, 100.0), osg::Vec3d(50.0, 40.0, 1.0));
    f.grid.zLevels = {0.0, 30.0, 90.0, 100.0, 250.0};
    const std::size_t n = f.grid.voxelCount();
    f.lobes = PhaseLobes::rayleighSchlick(0.8);
    for (std::size_t c = 0; c < n; ++c)
    {
        f.extinction.push_back(c % 4 == 0 ? 0.0f : 0.001f * float(c));
        f.albedo.push_back(0.5f + 0.4f * float(c % 3) / 2.0f);
        f.phaseWeights.push_back(float(c % 5));
        f.phaseWeights.push_back(1.0f);
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> fine = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(fine.valid()) << report.error;
    std::string error;
    osg::ref_ptr<CloudVolume> coarse = coarsenVolume(*fine, 2, 2, 3, error);
    ASSERT_TRUE(coarse.valid()) << error;
    const VolumeGrid& g = coarse->getGrid();
    EXPECT_EQ(g.nx, 3);
    EXPECT_EQ(g.ny, 2);
    EXPECT_EQ(g.nz, 2);
    EXPECT_EQ(g.zLevels, (std::vector<double>{0.0, 100.0, 250.0}));
    EXPECT_DOUBLE_EQ(g.dx, 100.0);
    // Optical mass (sigma * volume) and scattering (sigma * albedo * volume) summed: equal.
    auto sums = [](const CloudVolume& v, double& mass, double& scatter, double& rayleigh)
    {
        const VolumeGrid& vg = v.getGrid();
        mass = scatter = rayleigh = 0.0;
        for (int k = 0; k < vg.nz; ++k)
            for (int j = 0; j < vg.ny; ++j)
                for (int i = 0; i < vg.nx; ++i)
                {
                    const std::size_t c = vg.index(i, j, k);
                    const double m = double(v.getExtinction()[c]) * vg.dx * vg.dy * vg.dz(k);
                    const double s = m * double(v.getAlbedo()[c]);
                    const double w0 = v.getPhaseWeights()[2 * c], w1 = v.getPhaseWeights()[2 * c + 1];
                    mass += m;
                    scatter += s;
                    rayleigh += w0 + w1 > 0.0 ? s * w0 / (w0 + w1) : 0.0;
                }
    };
    double m0, s0, r0, m1, s1, r1;
    sums(*fine, m0, s0, r0);
    sums(*coarse, m1, s1, r1);
    EXPECT_NEAR(m1, m0, 1e-6 * m0);
    EXPECT_NEAR(s1, s0, 1e-6 * s0);
    EXPECT_NEAR(r1, r0, 1e-6 * r0) << "each lobe's share of the scattering";
    // A vertical path through whole coarse cells keeps its optical depth.
    const osg::Vec3d a(10.0 + 25.0, -20.0 + 20.0, 99.0), b(10.0 + 25.0, -20.0 + 20.0, 351.0);
    double tauCoarse = coarse->opticalDepth(a, b), tauFine = 0.0;
    for (int i = 0; i < 2; ++i)
        for (int j = 0; j < 2; ++j)
            tauFine += fine->opticalDepth(a + osg::Vec3d(50.0 * i, 40.0 * j, 0.0),
                                          b + osg::Vec3d(50.0 * i, 40.0 * j, 0.0));
    EXPECT_NEAR(tauCoarse, 0.25 * tauFine, 1e-6 * tauFine) << "the mean of the four columns it covers";
    EXPECT_FALSE(coarsenVolume(*fine, 0, 1, 1, error).valid());
    EXPECT_NE(error.find("at least 1"), std::string::npos) << error;
    osg::ref_ptr<CloudVolume> same = coarsenVolume(*fine, 1, 1, 1, error);
    ASSERT_TRUE(same.valid());
    EXPECT_EQ(same->getExtinction(), fine->getExtinction());
}
