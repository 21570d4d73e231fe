// CloudVolume: grid validation, repair and rejection of bad values, cell lookup, and the exact
// optical depth of a segment through the piecewise-constant extinction, in its hard cases.
// Repairs, rejections, geometry errors and coarsening: test_cloudvolume_repair.cpp.
#include "support/CloudVolumeTestUtil.h"

// ---------------------------------------------------------------------------------------------
// Grid

TEST(CloudVolume, GridUniformBoundsAndLevels)
{
    const VolumeGrid g =
        VolumeGrid::uniform(3, 4, 5, osg::Vec3d(10.0, -20.0, 100.0), osg::Vec3d(2.0, 0.5, 7.0));
    ASSERT_TRUE(g.validate().empty()) << g.validate();
    EXPECT_EQ(g.voxelCount(), 60u);
    ASSERT_EQ(g.zLevels.size(), 6u);
    EXPECT_EQ(g.zLevels[5], 35.0);
    EXPECT_TRUE(g.isUniformZ());
    EXPECT_EQ(g.index(2, 3, 4), 59u);
    const osg::BoundingBoxd box = g.bounds();
    EXPECT_EQ(box.xMin(), 10.0);
    EXPECT_EQ(box.xMax(), 16.0);
    EXPECT_EQ(box.yMin(), -20.0);
    EXPECT_EQ(box.yMax(), -18.0);
    EXPECT_EQ(box.zMin(), 100.0);
    EXPECT_EQ(box.zMax(), 135.0);

    VolumeGrid n = g;
    n.zLevels = {0.0, 1.0, 3.0, 4.0, 5.0, 6.0};
    EXPECT_FALSE(n.isUniformZ());
    EXPECT_DOUBLE_EQ(n.dz(1), 2.0);
}

TEST(CloudVolume, GridWithAZeroDimensionIsEmptyAndValid)
{
    VolumeGrid g;
    EXPECT_TRUE(g.validate().empty()) << g.validate();
    EXPECT_EQ(g.voxelCount(), 0u);
    EXPECT_FALSE(g.bounds().valid());

    g.nx = 0;
    g.ny = 5;
    g.nz = 5;
    EXPECT_TRUE(g.validate().empty()) << "0x5x5 without levels: " << g.validate();
    g.zLevels = {0, 1, 2, 3, 4, 5};
    EXPECT_TRUE(g.validate().empty()) << "0x5x5 with levels: " << g.validate();
    EXPECT_EQ(g.voxelCount(), 0u);
    g.zLevels = {0, 1, 2};
    EXPECT_TRUE(contains(g.validate(), "zLevels has 3 values")) << g.validate();

    VolumeGrid h = VolumeGrid::uniform(5, 0, 5, osg::Vec3d(), osg::Vec3d(1, 1, 1));
    EXPECT_TRUE(h.validate().empty()) << h.validate();
    EXPECT_EQ(h.voxelCount(), 0u);
}

TEST(CloudVolume, GridMessageNamesFieldAndValue)
{
    VolumeGrid g = validGrid();
    g.dx = -1.0;
    EXPECT_EQ(g.validate(), "VolumeGrid: dx = -1 m is not in [1e-06, 1e+09] m");
    g = validGrid();
    g.zLevels = {0.0, 10.0, 10.0000001};
    // Shortest round-trip formatting: two distinct levels never print as the same number.
    EXPECT_TRUE(contains(g.validate(), "thickness")) << g.validate();
    g.zLevels = {0.0, 10.0000001, 10.0};
    EXPECT_TRUE(contains(g.validate(), "zLevels[2] = 10 m is not above zLevels[1] = 10.0000001 m"))
        << g.validate();
}

// ---------------------------------------------------------------------------------------------
// Optical depth: the hard cases

TEST(CloudVolume, UniformPhaseWeightsFillEveryCellWithTheLobesWeights)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(3, 2, 2, osg::Vec3d(), osg::Vec3d(1.0, 1.0, 1.0));
    f.extinction.assign(f.grid.voxelCount(), 0.01f);
    f.albedo.assign(1, 0.9f);
    f.lobes = PhaseLobes::rayleighSchlick(0.5);
    f.setUniformPhaseWeights({0.25f, 0.75f});
    ASSERT_EQ(f.phaseWeights.size(), 24u);
    for (std::size_t c = 0; c < 12; ++c)
    {
        EXPECT_EQ(f.phaseWeights[2 * c], 0.25f) << c;
        EXPECT_EQ(f.phaseWeights[2 * c + 1], 0.75f) << c;
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    ASSERT_TRUE(v.valid()) << report.error;
    EXPECT_EQ(v->getPhaseWeights()[23], 0.75f);
}

TEST(CloudVolume, EmptyVolume)
{
    CloudVolume::Fields fields;
    fields.albedo.clear();
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(fields, CloudVolume::REJECT, report);
    ASSERT_TRUE(volume.valid()) << report.error;
    EXPECT_TRUE(report.ok());
    EXPECT_EQ(volume->getMaxExtinction(), 0.0f);
    EXPECT_EQ(volume->opticalDepth(osg::Vec3d(-1, -1, -1), osg::Vec3d(1, 1, 1)), 0.0);
    EXPECT_EQ(volume->opticalDepth(osg::Vec3d(0, 0, 0), osg::Vec3d(0, 0, 0)), 0.0);
    int i = -1, j = -1, k = -1;
    EXPECT_FALSE(volume->cellAt(osg::Vec3d(0, 0, 0), i, j, k));

    // A default-constructed volume is empty too.
    osg::ref_ptr<CloudVolume> blank = new CloudVolume;
    EXPECT_EQ(blank->opticalDepth(osg::Vec3d(-1, -1, -1), osg::Vec3d(1, 1, 1)), 0.0);

    // 0 x 5 x 5 with levels, and a single broadcast albedo, are an empty volume as well.
    CloudVolume::Fields flat;
    flat.grid = VolumeGrid::uniform(0, 5, 5, osg::Vec3d(), osg::Vec3d(1, 1, 1));
    flat.albedo.assign(1, 0.5f);
    flat.lobes = PhaseLobes::rayleighSchlick(0.5);
    osg::ref_ptr<CloudVolume> empty = CloudVolume::create(flat, CloudVolume::REJECT, report);
    ASSERT_TRUE(empty.valid()) << report.error;
    EXPECT_EQ(empty->opticalDepth(osg::Vec3d(-10, 2, 2), osg::Vec3d(10, 2, 2)), 0.0);
    EXPECT_TRUE(empty->getAlbedo().empty());
}

TEST(CloudVolume, SingleCellAxisAlignedAndDiagonalRays)
{
    const double sigma = double(0.37f);
    const osg::Vec3d o(10.0, -4.0, 100.0);
    const osg::Vec3d s(2.0, 3.0, 5.0);
    osg::ref_ptr<CloudVolume> v =
        makeVolume(makeFields(VolumeGrid::uniform(1, 1, 1, o, s), [](std::size_t) { return 0.37f; }));
    ASSERT_TRUE(v.valid());
    const osg::Vec3d c = o + osg::Vec3d(1.0, 1.5, 2.5);

    // Axis-aligned, from outside to outside, both directions.
    expectRelNear(sigma * 2.0, v->opticalDepth(c - osg::Vec3d(7, 0, 0), c + osg::Vec3d(9, 0, 0)), 1e-12);
    expectRelNear(sigma * 2.0, v->opticalDepth(c + osg::Vec3d(9, 0, 0), c - osg::Vec3d(7, 0, 0)), 1e-12);
    expectRelNear(sigma * 3.0, v->opticalDepth(c - osg::Vec3d(0, 50, 0), c + osg::Vec3d(0, 50, 0)), 1e-12);
    expectRelNear(sigma * 5.0, v->opticalDepth(c + osg::Vec3d(0, 0, 1e4), c - osg::Vec3d(0, 0, 1e4)), 1e-12);

    // The body diagonal, corner to corner, then extended beyond both corners.
    const double diagonal = std::sqrt(4.0 + 9.0 + 25.0);
    expectRelNear(sigma * diagonal, v->opticalDepth(o, o + s), 1e-12);
    expectRelNear(sigma * diagonal, v->opticalDepth(o + s, o), 1e-12);
    expectRelNear(sigma * diagonal, v->opticalDepth(o - s * 3.0, o + s * 4.0), 1e-12);

    // A face diagonal entering through one face and leaving through another.
    expectRelNear(sigma * std::sqrt(4.0 + 9.0),
                  v->opticalDepth(o + osg::Vec3d(-2, -3, 1), o + osg::Vec3d(4, 6, 1)), 1e-12);
}

TEST(CloudVolume, ThinColumnAlongYAndSlanted)
{
    const int N = 64;
    const osg::Vec3d o(-3.0, 7.0, 2.0);
    const double dy = 3.7;
    osg::ref_ptr<CloudVolume> v =
        makeVolume(makeFields(VolumeGrid::uniform(1, N, 1, o, osg::Vec3d(0.5, dy, 0.25)), distinctSigma));
    ASSERT_TRUE(v.valid());

    // Along y through the whole column: the plain sum.
    double sum = 0.0;
    for (int j = 0; j < N; ++j)
        sum += double(distinctSigma(std::size_t(j))) * dy;
    const osg::Vec3d a(o.x() + 0.25, o.y() - 20.0, o.z() + 0.125);
    const osg::Vec3d b(o.x() + 0.25, o.y() + N * dy + 20.0, o.z() + 0.125);
    expectRelNear(sum, v->opticalDepth(a, b), 1e-12);
    expectRelNear(sum, v->opticalDepth(b, a), 1e-12);

    // Slanted in all three axes but staying inside the one x and z cell: the depth is the
    // y-overlap of each cell, scaled by length / |delta y|.
    const osg::Vec3d s0(o.x() + 0.05, o.y() + 1.3, o.z() + 0.01);
    const osg::Vec3d s1(o.x() + 0.45, o.y() + 57.5 * dy, o.z() + 0.24);
    const double yLen = s1.y() - s0.y();
    double slanted = 0.0;
    for (int j = 0; j < N; ++j)
    {
        const double lo = std::max(s0.y(), o.y() + j * dy);
        const double hi = std::min(s1.y(), o.y() + (j + 1) * dy);
        if (hi > lo)
            slanted += double(distinctSigma(std::size_t(j))) * (hi - lo);
    }
    slanted *= (s1 - s0).length() / yLen;
    expectRelNear(slanted, v->opticalDepth(s0, s1), 1e-12);

    // Slanted and leaving through the side of the column.
    const osg::Vec3d e0(o.x() + 0.1, o.y() - 5.0, o.z() - 0.1);
    const osg::Vec3d e1(o.x() + 0.9, o.y() + 40.0 * dy, o.z() + 0.3);
    const double side = v->opticalDepth(e0, e1);
    EXPECT_GT(side, 0.0);
    expectRelNear(bruteForceDepth(*v, e0, e1), side, 1e-12);
}

TEST(CloudVolume, AbsurdSpacingsStayFiniteAndExact)
{
    const double spacings[] = {VolumeGrid::kMinSpacing, 1e-3, 1e6, VolumeGrid::kMaxSpacing};
    for (double h : spacings)
    {
        // The origin scales with the cells: an offset of 1 m would leave 1e-6 m cells only ten
        // significant digits, and the plain sum below would no longer be exact.
        const osg::Vec3d o = osg::Vec3d(1.0, -2.0, 3.0) * h;
        osg::ref_ptr<CloudVolume> v =
            makeVolume(makeFields(VolumeGrid::uniform(4, 3, 5, o, osg::Vec3d(h, h, h)), distinctSigma));
        ASSERT_TRUE(v.valid());
        // Along x through the row j = 1, k = 2: the plain sum.
        double sum = 0.0;
        for (int i = 0; i < 4; ++i)
            sum += double(v->extinction(i, 1, 2)) * h;
        const osg::Vec3d a = o + osg::Vec3d(-h, 1.5 * h, 2.5 * h);
        const osg::Vec3d b = o + osg::Vec3d(5.0 * h, 1.5 * h, 2.5 * h);
        expectRelNear(sum, v->opticalDepth(a, b), 1e-12);
        // A diagonal against the reference.
        const osg::Vec3d c = o + osg::Vec3d(-0.3 * h, -0.2 * h, -0.1 * h);
        const osg::Vec3d d = o + osg::Vec3d(4.4 * h, 3.1 * h, 5.2 * h);
        const double depth = v->opticalDepth(c, d);
        EXPECT_GT(depth, 0.0) << "spacing " << h;
        expectRelNear(bruteForceDepth(*v, c, d), depth, 1e-11);
    }

    // Wildly different spacings on the three axes at once.
    VolumeGrid mixed = VolumeGrid::uniform(3, 3, 2, osg::Vec3d(0, 0, 0), osg::Vec3d(1e-3, 1e6, 1.0));
    mixed.zLevels = {0.0, 1e-3, 1e6};
    osg::ref_ptr<CloudVolume> v = makeVolume(makeFields(mixed, distinctSigma));
    ASSERT_TRUE(v.valid());
    const osg::Vec3d a(-1e-3, -1e6, -1.0), b(4e-3, 4e6, 2e6);
    const double depth = v->opticalDepth(a, b);
    EXPECT_GT(depth, 0.0);
    expectRelNear(bruteForceDepth(*v, a, b), depth, 1e-11);
}

TEST(CloudVolume, NonUniformZLevelsVerticalRay)
{
    VolumeGrid g = VolumeGrid::uniform(1, 1, 4, osg::Vec3d(0, 0, 50.0), osg::Vec3d(1, 1, 1));
    g.zLevels = {0.0, 10.0, 30.0, 70.0, 150.0};
    const float sigma[4] = {0.125f, 0.25f, 0.375f, 0.5f};
    osg::ref_ptr<CloudVolume> v = makeVolume(makeFields(g, [&](std::size_t c) { return sigma[c]; }));
    ASSERT_TRUE(v.valid());
    EXPECT_FALSE(v->getGrid().isUniformZ());

    // 0.125 * 10 + 0.25 * 20 + 0.375 * 40 + 0.5 * 80 = 61.25.
    const osg::Vec3d below(0.5, 0.5, 40.0), above(0.5, 0.5, 250.0);
    EXPECT_NEAR(61.25, v->opticalDepth(below, above), 61.25 * 1e-12);
    EXPECT_NEAR(61.25, v->opticalDepth(above, below), 61.25 * 1e-12);
    // From inside level 1 to inside level 3: 0.25 * 10 + 0.375 * 40 + 0.5 * 30 = 32.5.
    EXPECT_NEAR(32.5, v->opticalDepth(osg::Vec3d(0.5, 0.5, 70.0), osg::Vec3d(0.5, 0.5, 150.0)), 32.5 * 1e-12);
    // Starting and ending exactly on level boundaries: level 2 alone, 0.375 * 40 = 15.
    EXPECT_NEAR(15.0, v->opticalDepth(osg::Vec3d(0.5, 0.5, 80.0), osg::Vec3d(0.5, 0.5, 120.0)), 15.0 * 1e-12);
    EXPECT_NEAR(15.0, v->opticalDepth(osg::Vec3d(0.5, 0.5, 120.0), osg::Vec3d(0.5, 0.5, 80.0)), 15.0 * 1e-12);
    // A slanted ray against the reference.
    const osg::Vec3d a(-0.2, 0.1, 45.0), b(1.3, 0.9, 230.0);
    expectRelNear(bruteForceDepth(*v, a, b), v->opticalDepth(a, b), 1e-12);
}

TEST(CloudVolume, RayAlongCellBoundaryPlane)
{
    osg::ref_ptr<CloudVolume> v =
        makeVolume(makeFields(VolumeGrid::uniform(2, 2, 2, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1)),
                              [](std::size_t c)
                              {
                                  return float(c + 1); // cell (i, j, k) has extinction 1 + i + 2j + 4k
                              }));
    ASSERT_TRUE(v.valid());
    auto sigma = [&](int i, int j, int k) { return double(v->extinction(i, j, k)); };

    // In the inner plane x = 1 the half-open rule puts the ray in cells i = 1.
    EXPECT_DOUBLE_EQ(sigma(1, 0, 0) + sigma(1, 1, 0),
                     v->opticalDepth(osg::Vec3d(1, -1, 0.5), osg::Vec3d(1, 3, 0.5)));
    EXPECT_DOUBLE_EQ(sigma(1, 0, 0) + sigma(1, 1, 0),
                     v->opticalDepth(osg::Vec3d(1, 3, 0.5), osg::Vec3d(1, -1, 0.5)));
    // In the far face x = 2 it belongs to the last cells, in the near face x = 0 to the first.
    EXPECT_DOUBLE_EQ(sigma(1, 0, 1) + sigma(1, 1, 1),
                     v->opticalDepth(osg::Vec3d(2, -1, 1.5), osg::Vec3d(2, 3, 1.5)));
    EXPECT_DOUBLE_EQ(sigma(0, 0, 1) + sigma(0, 1, 1),
                     v->opticalDepth(osg::Vec3d(0, -1, 1.5), osg::Vec3d(0, 3, 1.5)));
    // Along the inner edge x = 1, z = 1 (four cells meet): cells i = 1, k = 1.
    EXPECT_DOUBLE_EQ(sigma(1, 0, 1) + sigma(1, 1, 1),
                     v->opticalDepth(osg::Vec3d(1, -1, 1), osg::Vec3d(1, 3, 1)));
    // A diagonal lying in the plane x = 1 crosses the inner edge y = z = 1 exactly.
    const double r2 = std::sqrt(2.0);
    EXPECT_NEAR((sigma(1, 0, 0) + sigma(1, 1, 1)) * r2,
                v->opticalDepth(osg::Vec3d(1, 0, 0), osg::Vec3d(1, 2, 2)), 1e-12);
    EXPECT_NEAR((sigma(1, 0, 0) + sigma(1, 1, 1)) * r2,
                v->opticalDepth(osg::Vec3d(1, 2, 2), osg::Vec3d(1, 0, 0)), 1e-12);
    // Through the centre vertex (1, 1, 1) along the body diagonal.
    const double r3 = std::sqrt(3.0);
    EXPECT_NEAR((sigma(0, 0, 0) + sigma(1, 1, 1)) * r3,
                v->opticalDepth(osg::Vec3d(0, 0, 0), osg::Vec3d(2, 2, 2)), 1e-12);
    EXPECT_NEAR((sigma(1, 1, 0) + sigma(0, 0, 1)) * r3,
                v->opticalDepth(osg::Vec3d(2, 2, 0), osg::Vec3d(0, 0, 2)), 1e-12);
    // Touching the box only along an outer edge or at a corner has zero length.
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(-1, 1, 3), osg::Vec3d(1, -1, 3)));
}

TEST(CloudVolume, RayStartsAndEndsInsideOneCell)
{
    osg::ref_ptr<CloudVolume> v = makeVolume(makeFields(
        VolumeGrid::uniform(4, 4, 4, osg::Vec3d(-2, -2, 0), osg::Vec3d(1, 1, 0.5)), distinctSigma));
    ASSERT_TRUE(v.valid());
    const osg::Vec3d a(0.1, -0.9, 1.6), b(0.8, -0.2, 1.9); // both in cell (2, 1, 3)
    int i, j, k;
    ASSERT_TRUE(v->cellAt(a, i, j, k));
    EXPECT_EQ(i, 2);
    EXPECT_EQ(j, 1);
    EXPECT_EQ(k, 3);
    const double expected = double(v->extinction(2, 1, 3)) * (b - a).length();
    EXPECT_NEAR(expected, v->opticalDepth(a, b), expected * 1e-12);
    EXPECT_NEAR(expected, v->opticalDepth(b, a), expected * 1e-12);
}

TEST(CloudVolume, RayEntirelyOutside)
{
    osg::ref_ptr<CloudVolume> v = makeVolume(
        makeFields(VolumeGrid::uniform(3, 3, 3, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1)), distinctSigma));
    ASSERT_TRUE(v.valid());
    // Parallel to a face, off the grid.
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(-1, 3.5, 1), osg::Vec3d(4, 3.5, 1)));
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(1, 1, -0.5), osg::Vec3d(2, 2, -0.5)));
    // Ending before the grid, and starting after it (on the line through it).
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(-5, 1.5, 1.5), osg::Vec3d(-0.1, 1.5, 1.5)));
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(3.1, 1.5, 1.5), osg::Vec3d(9, 1.5, 1.5)));
    // Passing by a corner.
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(-1, 0.5, 5), osg::Vec3d(0.5, -1, 5)));
    EXPECT_EQ(0.0, v->opticalDepth(osg::Vec3d(3.2, -1, 1), osg::Vec3d(4, 1, 1)));
}

TEST(CloudVolume, DegenerateSegment)
{
    osg::ref_ptr<CloudVolume> v = makeVolume(
        makeFields(VolumeGrid::uniform(3, 3, 3, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1)), distinctSigma));
    ASSERT_TRUE(v.valid());
    for (const osg::Vec3d& p :
         {osg::Vec3d(1.5, 1.5, 1.5), osg::Vec3d(1, 1, 1), osg::Vec3d(3, 3, 3), osg::Vec3d(-4, 2, 2)})
        EXPECT_EQ(0.0, v->opticalDepth(p, p));
}

TEST(CloudVolume, NonFiniteEndpointGivesNaN)
{
    // A NaN endpoint is a caller's bug: the answer is NaN, never a hang or a crash.
    osg::ref_ptr<CloudVolume> v = makeVolume(
        makeFields(VolumeGrid::uniform(2, 2, 2, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1)), distinctSigma));
    ASSERT_TRUE(v.valid());
    EXPECT_TRUE(std::isnan(v->opticalDepth(osg::Vec3d(kNaN, 0, 0), osg::Vec3d(1, 1, 1))));
    EXPECT_TRUE(std::isnan(v->opticalDepth(osg::Vec3d(0, 0, 0), osg::Vec3d(1, kInf, 1))));
}

TEST(CloudVolume, HugeEndpointsDoNotOverflow)
{
    osg::ref_ptr<CloudVolume> v = makeVolume(
        makeFields(VolumeGrid::uniform(2, 2, 2, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1)), distinctSigma));
    ASSERT_TRUE(v.valid());
    const double expected = double(v->extinction(0, 0, 0)) + double(v->extinction(1, 0, 0));
    // Endpoints 1e9 m away from a 2 m grid: the segment parameter still resolves the cells to
    // about 1e-7 m.
    EXPECT_NEAR(expected, v->opticalDepth(osg::Vec3d(-1e9, 0.5, 0.5), osg::Vec3d(1e9, 0.5, 0.5)), 1e-6);
    // b - a overflows to Inf here. No double parameter along 2e308 m resolves a 2 m grid, so the
    // depth cannot be exact; it must still be a finite number between 0 and the true value.
    const double depth = v->opticalDepth(osg::Vec3d(-1e308, 0.5, 0.5), osg::Vec3d(1e308, 0.5, 0.5));
    EXPECT_TRUE(std::isfinite(depth));
    EXPECT_GE(depth, 0.0);
    EXPECT_LE(depth, expected * (1.0 + 1e-9));
    const double far = v->opticalDepth(osg::Vec3d(-1e308, -1e308, 0.5), osg::Vec3d(1e308, 1e308, 0.5));
    EXPECT_TRUE(std::isfinite(far));
}

TEST(CloudVolume, RandomRaysMatchBruteForce)
{
    VolumeGrid g;
    g.nx = 5;
    g.ny = 4;
    g.nz = 3;
    g.origin = osg::Vec3d(-1.0, 2.0, 0.5);
    g.dx = 0.7;
    g.dy = 1.3;
    g.zLevels = {0.0, 1.5, 2.0, 5.0};
    osg::ref_ptr<CloudVolume> v = makeVolume(makeFields(g, distinctSigma));
    ASSERT_TRUE(v.valid());
    const osg::BoundingBoxd box = g.bounds();

    Pcg32 rng(12345);
    // A coordinate in a box 30 % larger than the grid; one time in three snapped onto a cell
    // boundary, so rays start, end and run on boundaries often.
    auto coordinate = [&](int axis)
    {
        const double lo = box._min[axis], hi = box._max[axis], pad = 0.3 * (hi - lo);
        if (rng.nextUInt() % 3 == 0)
        {
            const int n = axis == 0 ? g.nx : axis == 1 ? g.ny : g.nz;
            const int b = int(rng.nextUInt() % std::uint32_t(n + 1));
            return axis == 0   ? g.origin.x() + b * g.dx
                   : axis == 1 ? g.origin.y() + b * g.dy
                               : g.origin.z() + g.zLevels[b];
        }
        return lo - pad + (hi - lo + 2.0 * pad) * rng.nextDouble();
    };
    int nonZero = 0;
    for (int r = 0; r < 4000; ++r)
    {
        osg::Vec3d a(coordinate(0), coordinate(1), coordinate(2));
        osg::Vec3d b(coordinate(0), coordinate(1), coordinate(2));
        // Now and then share coordinates: axis-parallel rays and rays in boundary planes.
        if (r % 5 == 0)
            b.x() = a.x();
        if (r % 7 == 0)
            b.z() = a.z();
        const double expected = bruteForceDepth(*v, a, b);
        const double depth = v->opticalDepth(a, b);
        ASSERT_NEAR(expected, depth, 1e-12 * (1.0 + expected)) << "ray " << r;
        ASSERT_NEAR(expected, v->opticalDepth(b, a), 1e-12 * (1.0 + expected)) << "reversed ray " << r;
        if (expected > 0.0)
            ++nonZero;
    }
    EXPECT_GT(nonZero, 1000);
}

TEST(CloudVolume, CellAtIsHalfOpen)
{
    VolumeGrid g = VolumeGrid::uniform(3, 2, 3, osg::Vec3d(0.0, 0.0, 10.0), osg::Vec3d(0.1, 1, 1));
    g.zLevels = {0.0, 10.0, 30.0, 70.0};
    osg::ref_ptr<CloudVolume> v = makeVolume(makeFields(g, distinctSigma));
    ASSERT_TRUE(v.valid());
    int i = -1, j = -1, k = -1;
    // 0.1 and 0.2 are not exact in binary: the lookup must still agree with origin + i dx.
    ASSERT_TRUE(v->cellAt(osg::Vec3d(0.1, 1.0, 20.0), i, j, k));
    EXPECT_EQ(i, 1);
    EXPECT_EQ(j, 1);
    EXPECT_EQ(k, 1);
    ASSERT_TRUE(v->cellAt(osg::Vec3d(2.0 * 0.1, 0.0, 10.0), i, j, k));
    EXPECT_EQ(i, 2);
    EXPECT_EQ(j, 0);
    EXPECT_EQ(k, 0);
    // The far boundary belongs to the last cell.
    ASSERT_TRUE(v->cellAt(osg::Vec3d(3.0 * 0.1, 2.0, 80.0), i, j, k));
    EXPECT_EQ(i, 2);
    EXPECT_EQ(j, 1);
    EXPECT_EQ(k, 2);
    // Either side of the non-uniform level boundary at z = 10 + 30.
    ASSERT_TRUE(v->cellAt(osg::Vec3d(0.05, 0.5, std::nextafter(40.0, 0.0)), i, j, k));
    EXPECT_EQ(k, 1);
    ASSERT_TRUE(v->cellAt(osg::Vec3d(0.05, 0.5, 40.0), i, j, k));
    EXPECT_EQ(k, 2);
    EXPECT_FALSE(v->cellAt(osg::Vec3d(std::nextafter(0.0, -1.0), 0.5, 20.0), i, j, k));
    EXPECT_FALSE(v->cellAt(osg::Vec3d(0.05, 0.5, 80.0001), i, j, k));
    EXPECT_FALSE(v->cellAt(osg::Vec3d(kNaN, 0.5, 20.0), i, j, k));
}

TEST(CloudVolume, PhaseMixtureOfCell)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.lobes = PhaseLobes::rayleighSchlick(0.6);
    for (std::size_t c = 0; c < 8; ++c)
    {
        f.phaseWeights.push_back(0.1f * float(c));
        f.phaseWeights.push_back(1.0f - 0.1f * float(c));
    }
    osg::ref_ptr<CloudVolume> v = makeVolume(f);
    ASSERT_TRUE(v.valid());
    const optics::PhaseMixture m = v->phaseMixture(1, 0, 1); // cell 5
    EXPECT_EQ(m.kind[0], optics::CLOUDS_PHASE_RAYLEIGH);
    EXPECT_EQ(m.kind[1], optics::CLOUDS_PHASE_SCHLICK);
    EXPECT_EQ(m.param[1], 0.6);
    EXPECT_EQ(m.beta[0], double(0.5f));
    EXPECT_EQ(m.beta[1], double(1.0f - 0.5f));
    EXPECT_EQ(m.beta[2], 0.0);
    EXPECT_EQ(m.beta[3], 0.0);

    // No lobes at all: every weight 0, which the optics code treats as isotropic.
    CloudVolume::Fields iso = makeFields(validGrid(), distinctSigma);
    osg::ref_ptr<CloudVolume> w = makeVolume(iso);
    ASSERT_TRUE(w.valid());
    const optics::PhaseMixture mi = w->phaseMixture(1, 1, 1);
    EXPECT_EQ(optics::phaseMixtureWeightSum(mi), 0.0);
    EXPECT_DOUBLE_EQ(optics::phaseMixture(mi, 0.3), optics::phaseIsotropic());
    EXPECT_EQ(w->getReport().zeroPhaseWeights, 0u);
}

TEST(CloudVolume, CopyConstructorCopiesEverything)
{
    CloudVolume::Fields f = makeFields(validGrid(), distinctSigma);
    f.extinction[3] = -1.0f; // one repair, so the report is not the default one
    f.lobes = PhaseLobes::single(optics::CLOUDS_PHASE_HG, 0.7);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid());
    osg::ref_ptr<CloudVolume> c = new CloudVolume(*v, osg::CopyOp::DEEP_COPY_ALL);
    EXPECT_EQ(c->getGrid().nx, 2);
    EXPECT_EQ(c->getGrid().zLevels, v->getGrid().zLevels);
    EXPECT_EQ(c->getExtinction(), v->getExtinction());
    EXPECT_EQ(c->getAlbedo(), v->getAlbedo());
    EXPECT_EQ(c->getPhaseWeights(), v->getPhaseWeights());
    EXPECT_EQ(c->getLobes().count, 1);
    EXPECT_EQ(c->getLobes().param[0], 0.7);
    EXPECT_EQ(c->getMaxExtinction(), v->getMaxExtinction());
    EXPECT_EQ(c->getReport().negativeExtinction, 1u);
    osg::ref_ptr<osg::Object> cloned = v->clone(osg::CopyOp::SHALLOW_COPY);
    const CloudVolume* cv = dynamic_cast<const CloudVolume*>(cloned.get());
    ASSERT_NE(cv, nullptr);
    EXPECT_EQ(cv->opticalDepth(osg::Vec3d(-1, 0.5, 0.5), osg::Vec3d(3, 0.5, 0.5)),
              v->opticalDepth(osg::Vec3d(-1, 0.5, 0.5), osg::Vec3d(3, 0.5, 0.5)));
}

// ---------------------------------------------------------------------------------------------
// Repair and rejection of bad values
