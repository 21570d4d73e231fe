// CloudVolume: grid validation, repair and rejection of bad values, cell lookup, and the exact
// optical depth of a segment through the piecewise-constant extinction, in its hard cases.
#include <osgClouds/CloudVolume>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace
{
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
const float kNaNf = std::numeric_limits<float>::quiet_NaN();
const float kInff = std::numeric_limits<float>::infinity();

// A grid with the given fields; extinction of cell c is sigma(c).
CloudVolume::Fields makeFields(const VolumeGrid& grid, const std::function<float(std::size_t)>& sigma)
{
    CloudVolume::Fields fields;
    fields.grid = grid;
    const std::size_t n = grid.voxelCount();
    fields.extinction.resize(n);
    for (std::size_t c = 0; c < n; ++c)
        fields.extinction[c] = sigma(c);
    fields.albedo.assign(1, 0.9f);
    return fields;
}

osg::ref_ptr<CloudVolume> makeVolume(CloudVolume::Fields fields)
{
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(fields), CloudVolume::REJECT, report);
    EXPECT_TRUE(volume.valid()) << report.error;
    return volume;
}

// A distinct extinction per cell, so that a wrong cell shows.
float distinctSigma(std::size_t c)
{
    return 0.01f * float(c % 17 + 1) + 0.001f * float(c % 5);
}

// The reference: each cell's box intersected with the segment on its own (slab method), no
// traversal. An axis the segment does not move along selects cells by the half-open rule, the far
// boundary belonging to the last cell, as CloudVolume documents.
double bruteForceDepth(const CloudVolume& volume, const osg::Vec3d& a, const osg::Vec3d& b)
{
    const VolumeGrid& g = volume.getGrid();
    const osg::Vec3d d = b - a;
    double sum = 0.0;
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                const double lo[3] = {g.origin.x() + i * g.dx, g.origin.y() + j * g.dy,
                                      g.origin.z() + g.zLevels[k]};
                const double hi[3] = {g.origin.x() + (i + 1) * g.dx, g.origin.y() + (j + 1) * g.dy,
                                      g.origin.z() + g.zLevels[k + 1]};
                const bool last[3] = {i == g.nx - 1, j == g.ny - 1, k == g.nz - 1};
                double t0 = 0.0, t1 = 1.0;
                bool inside = true;
                for (int ax = 0; ax < 3 && inside; ++ax)
                {
                    if (d[ax] == 0.0)
                    {
                        inside = a[ax] >= lo[ax] && (a[ax] < hi[ax] || (last[ax] && a[ax] == hi[ax]));
                        continue;
                    }
                    double s0 = (lo[ax] - a[ax]) / d[ax], s1 = (hi[ax] - a[ax]) / d[ax];
                    if (s0 > s1)
                        std::swap(s0, s1);
                    t0 = std::max(t0, s0);
                    t1 = std::min(t1, s1);
                }
                if (inside && t1 > t0)
                    sum += double(volume.extinction(i, j, k)) * (t1 - t0);
            }
    return sum * d.length();
}

void expectRelNear(double expected, double actual, double rel)
{
    EXPECT_TRUE(std::isfinite(actual));
    EXPECT_NEAR(expected, actual, rel * std::max(std::abs(expected), 1e-300)) << "expected " << expected;
}

VolumeGrid validGrid()
{
    return VolumeGrid::uniform(2, 2, 2, osg::Vec3d(0.0, 0.0, 0.0), osg::Vec3d(1.0, 1.0, 1.0));
}

bool contains(const std::string& text, const std::string& part)
{
    return text.find(part) != std::string::npos;
}
} // namespace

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
    auto sums = [](const CloudVolume& v, double& mass, double& scatter, double& rayleigh) {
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
            tauFine += fine->opticalDepth(a + osg::Vec3d(50.0 * i, 40.0 * j, 0.0), b + osg::Vec3d(50.0 * i, 40.0 * j, 0.0));
    EXPECT_NEAR(tauCoarse, 0.25 * tauFine, 1e-6 * tauFine) << "the mean of the four columns it covers";
    EXPECT_FALSE(coarsenVolume(*fine, 0, 1, 1, error).valid());
    EXPECT_NE(error.find("at least 1"), std::string::npos) << error;
    osg::ref_ptr<CloudVolume> same = coarsenVolume(*fine, 1, 1, 1, error);
    ASSERT_TRUE(same.valid());
    EXPECT_EQ(same->getExtinction(), fine->getExtinction());
}
