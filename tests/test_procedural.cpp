// The procedural cumulus field: determinism, coverage, bounds, phase weights, parameter checks.
#include <osgClouds/Optics>
#include <osgClouds/ProceduralCumulus>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstring>
#include <functional>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace
{
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

// A small field with the default physics: 48 x 48 x 20 cells over 48 km x 48 km x 10 km.
ProceduralCumulusParams smallParams()
{
    ProceduralCumulusParams p;
    p.nx = 48;
    p.ny = 48;
    p.nz = 20;
    p.sizeX = 48e3;
    p.sizeY = 48e3;
    p.height = 10e3;
    return p;
}

osg::ref_ptr<CloudVolume> make(const ProceduralCumulusParams& p)
{
    std::string error;
    osg::ref_ptr<CloudVolume> v = makeProceduralCumulus(p, &error);
    EXPECT_TRUE(v.valid()) << error;
    EXPECT_TRUE(error.empty()) << error;
    return v;
}

// FNV-1a over the bytes of a float array.
std::uint64_t checksum(const std::vector<float>& values)
{
    std::uint64_t h = 1469598103934665603ull;
    for (float f : values)
    {
        std::uint32_t bits;
        std::memcpy(&bits, &f, sizeof bits);
        for (int b = 0; b < 4; ++b)
        {
            h ^= (bits >> (8 * b)) & 0xffu;
            h *= 1099511628211ull;
        }
    }
    return h;
}

// Fraction of the columns holding any extinction > 0.
double cloudyColumnFraction(const CloudVolume& v)
{
    const VolumeGrid& g = v.getGrid();
    std::size_t cloudy = 0;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
            for (int k = 0; k < g.nz; ++k)
                if (v.extinction(i, j, k) > 0.0f)
                {
                    ++cloudy;
                    break;
                }
    return double(cloudy) / double(g.nx * g.ny);
}
} // namespace

TEST(ProceduralCumulus, SameSeedGivesIdenticalBytes)
{
    ProceduralCumulusParams p = smallParams();
    p.seed = 77;
    osg::ref_ptr<CloudVolume> a = make(p);
    osg::ref_ptr<CloudVolume> b = make(p);
    ASSERT_TRUE(a.valid() && b.valid());
    ASSERT_EQ(a->getExtinction().size(), b->getExtinction().size());
    EXPECT_EQ(0, std::memcmp(a->getExtinction().data(), b->getExtinction().data(),
                             a->getExtinction().size() * sizeof(float)));
    EXPECT_EQ(0, std::memcmp(a->getPhaseWeights().data(), b->getPhaseWeights().data(),
                             a->getPhaseWeights().size() * sizeof(float)));
    EXPECT_GT(a->getMaxExtinction(), 0.0f);
}

TEST(ProceduralCumulus, DifferentSeedsDiffer)
{
    ProceduralCumulusParams p = smallParams();
    p.seed = 1;
    osg::ref_ptr<CloudVolume> a = make(p);
    p.seed = 2;
    osg::ref_ptr<CloudVolume> b = make(p);
    ASSERT_TRUE(a.valid() && b.valid());
    // Not merely different somewhere: the cloud masks disagree in many columns.
    std::size_t differ = 0;
    const std::vector<float>& ea = a->getExtinction();
    const std::vector<float>& eb = b->getExtinction();
    for (std::size_t c = 0; c < ea.size(); ++c)
        if ((ea[c] > 0.0f) != (eb[c] > 0.0f))
            ++differ;
    EXPECT_GT(differ, ea.size() / 50);
}

// Cross-platform determinism: the field is built from integer hashing and correctly rounded
// operations only, so these bytes are the same on every IEEE-754 platform, provided the compiler
// does not fuse multiply-adds (see ProceduralCumulus.cpp). If the cloud model is changed on
// purpose, update the value (and say so in the change).
TEST(ProceduralCumulus, GoldenChecksum)
{
    ProceduralCumulusParams p;
    p.nx = 24;
    p.ny = 20;
    p.nz = 12;
    p.sizeX = 24e3;
    p.sizeY = 20e3;
    p.height = 8e3;
    p.cloudBase = 1000.0;
    p.cloudTop = 6000.0;
    p.seed = 2016;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(checksum(v->getExtinction()), 0x3754c682cc5020b8ull)
        << std::hex << checksum(v->getExtinction());
}

TEST(ProceduralCumulus, CoverageMet)
{
    // The footprint is the coverage map thresholded at its (1 - coverage) quantile, and the
    // erosion never empties a column of the footprint, so the fraction of columns with any
    // cloud is the requested coverage to within one column in 2304 plus ties; 0.005 is stated.
    for (double coverage : {0.0, 0.05, 0.2, 0.35, 0.6, 0.9, 1.0})
        for (std::uint32_t seed : {1u, 9u})
        {
            ProceduralCumulusParams p = smallParams();
            p.coverage = coverage;
            p.seed = seed;
            osg::ref_ptr<CloudVolume> v = make(p);
            ASSERT_TRUE(v.valid());
            EXPECT_NEAR(coverage, cloudyColumnFraction(*v), 0.005)
                << "coverage " << coverage << " seed " << seed;
        }
}

TEST(ProceduralCumulus, CloudsAreOpticallyThick)
{
    // Coverage is not met by wisps: most cloudy columns have a vertical optical depth above 1.
    ProceduralCumulusParams p = smallParams();
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    const VolumeGrid& g = v->getGrid();
    std::size_t thick = 0;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            const osg::Vec3d x(g.origin.x() + (i + 0.5) * g.dx, g.origin.y() + (j + 0.5) * g.dy, 0.0);
            if (v->opticalDepth(x, x + osg::Vec3d(0, 0, p.height)) > 1.0)
                ++thick;
        }
    EXPECT_GT(double(thick) / double(g.nx * g.ny), 0.7 * p.coverage);
}

TEST(ProceduralCumulus, ExtinctionWithinBoundsAndLayer)
{
    ProceduralCumulusParams p = smallParams();
    p.cloudBase = 1234.0; // not on a level boundary
    p.cloudTop = 5678.0;
    p.peakExtinction = 0.05;
    p.coverage = 0.5;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    const VolumeGrid& g = v->getGrid();
    const double dz = p.height / p.nz;
    float highest = 0.0f;
    double lowestBottom = kInf, highestTop = -kInf;
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                const float e = v->extinction(i, j, k);
                ASSERT_TRUE(std::isfinite(e));
                ASSERT_GE(e, 0.0f);
                ASSERT_LE(e, float(p.peakExtinction));
                if (e > 0.0f)
                {
                    highest = std::max(highest, e);
                    lowestBottom = std::min(lowestBottom, g.zLevels[k]);
                    highestTop = std::max(highestTop, g.zLevels[k + 1]);
                }
            }
    EXPECT_GE(lowestBottom, p.cloudBase - dz);
    EXPECT_LE(highestTop, p.cloudTop + dz);
    // The field is not trivially inside the bounds: it reaches near the peak and spans the layer.
    EXPECT_GT(highest, 0.5f * float(p.peakExtinction));
    EXPECT_LT(lowestBottom, p.cloudBase + dz);
    EXPECT_GT(highestTop, p.cloudTop - 3.0 * dz);
}

TEST(ProceduralCumulus, FlatBaseAndTowersOfDifferentHeight)
{
    ProceduralCumulusParams p = smallParams();
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    const VolumeGrid& g = v->getGrid();
    int minBase = g.nz, maxBase = -1, minTop = g.nz, maxTop = -1;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            int base = -1, top = -1;
            for (int k = 0; k < g.nz; ++k)
                if (v->extinction(i, j, k) > 0.0f)
                {
                    if (base < 0)
                        base = k;
                    top = k;
                }
            if (base < 0)
                continue;
            minBase = std::min(minBase, base);
            maxBase = std::max(maxBase, base);
            minTop = std::min(minTop, top);
            maxTop = std::max(maxTop, top);
        }
    // Every cloud starts in the same level: the first whose centre is above the base.
    EXPECT_EQ(minBase, maxBase);
    EXPECT_EQ(minBase, int(std::floor(p.cloudBase / (p.height / p.nz) + 0.5)));
    // Thin clouds at the footprints' edges, towers near cloudTop in the middle.
    EXPECT_LE(minTop, minBase + 2);
    EXPECT_GE(maxTop, int(p.cloudTop / (p.height / p.nz)) - 2);
}

TEST(ProceduralCumulus, PhaseWeightsNormalised)
{
    ProceduralCumulusParams p = smallParams();
    p.g = 0.8;
    p.smallParticleShare = 0.1;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    const PhaseLobes& lobes = v->getLobes();
    ASSERT_EQ(lobes.count, 2);
    EXPECT_EQ(lobes.kind[0], optics::CLOUDS_PHASE_RAYLEIGH);
    EXPECT_EQ(lobes.kind[1], optics::CLOUDS_PHASE_SCHLICK);
    EXPECT_EQ(lobes.param[1], optics::schlickKFromG(0.8));
    const std::vector<float>& w = v->getPhaseWeights();
    const std::vector<float>& e = v->getExtinction();
    ASSERT_EQ(w.size(), 2 * e.size());
    double shareSum = 0.0;
    std::size_t cloudy = 0;
    for (std::size_t c = 0; c < e.size(); ++c)
    {
        ASSERT_GE(w[2 * c], 0.0f);
        ASSERT_LE(w[2 * c], 1.0f);
        ASSERT_GE(w[2 * c + 1], 0.0f);
        ASSERT_LE(w[2 * c + 1], 1.0f);
        ASSERT_NEAR(1.0, double(w[2 * c]) + double(w[2 * c + 1]), 1e-6);
        if (e[c] > 0.0f)
        {
            shareSum += w[2 * c];
            ++cloudy;
        }
    }
    ASSERT_GT(cloudy, 0u);
    // The share is modulated (by up to +-s (1 - s) / 4) but its mean over the cloud stays near the parameter.
    EXPECT_NEAR(0.1, shareSum / double(cloudy), 0.025);
    EXPECT_EQ(v->getReport().zeroPhaseWeights, 0u);

    // The pure cases stay pure.
    for (double share : {0.0, 1.0})
    {
        p.smallParticleShare = share;
        osg::ref_ptr<CloudVolume> x = make(p);
        ASSERT_TRUE(x.valid());
        for (std::size_t c = 0; c < x->getExtinction().size(); ++c)
        {
            ASSERT_EQ(x->getPhaseWeights()[2 * c], float(share));
            ASSERT_EQ(x->getPhaseWeights()[2 * c + 1], float(1.0 - share));
        }
    }
}

TEST(ProceduralCumulus, AlbedoEverywhere)
{
    ProceduralCumulusParams p = smallParams();
    p.albedo = 0.97;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getAlbedo(), std::vector<float>(v->getExtinction().size(), 0.97f));
    EXPECT_EQ(v->getReport().repaired(), 0u);
}

TEST(ProceduralCumulus, ZeroPeakGivesClearSky)
{
    ProceduralCumulusParams p = smallParams();
    p.peakExtinction = 0.0;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getMaxExtinction(), 0.0f);
    EXPECT_EQ(cloudyColumnFraction(*v), 0.0);
}

TEST(ProceduralCumulus, SingleCellGrid)
{
    ProceduralCumulusParams p;
    p.nx = p.ny = p.nz = 1;
    p.coverage = 1.0;
    osg::ref_ptr<CloudVolume> v = make(p);
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getGrid().voxelCount(), 1u);
    // The one level's centre (5 km) lies inside the cloud layer, and the column is cloudy.
    EXPECT_GT(v->extinction(0, 0, 0), 0.0f);
}

TEST(ProceduralCumulus, DefaultFieldShapeAndDeterminism)
{
    const ProceduralCumulusParams p;
    EXPECT_TRUE(p.validate().empty()) << p.validate();
    osg::ref_ptr<CloudVolume> a = make(p);
    ASSERT_TRUE(a.valid());
    const VolumeGrid& g = a->getGrid();
    EXPECT_EQ(g.nx, 400);
    EXPECT_EQ(g.ny, 400);
    EXPECT_EQ(g.nz, 50);
    EXPECT_TRUE(g.isUniformZ());
    const osg::BoundingBoxd box = g.bounds();
    EXPECT_DOUBLE_EQ(box.xMin(), -200e3);
    EXPECT_DOUBLE_EQ(box.xMax(), 200e3);
    EXPECT_DOUBLE_EQ(box.yMin(), -200e3);
    EXPECT_DOUBLE_EQ(box.yMax(), 200e3);
    EXPECT_EQ(box.zMin(), 0.0);
    EXPECT_EQ(box.zMax(), 10e3);
    EXPECT_DOUBLE_EQ(g.dx, 1000.0);
    EXPECT_DOUBLE_EQ(g.dz(0), 200.0);
    osg::ref_ptr<CloudVolume> b = make(p);
    ASSERT_TRUE(b.valid());
    EXPECT_EQ(checksum(a->getExtinction()), checksum(b->getExtinction()));
    EXPECT_EQ(checksum(a->getPhaseWeights()), checksum(b->getPhaseWeights()));
}

TEST(ProceduralCumulus, BadParametersRejected)
{
    struct Case
    {
        const char* name;
        std::function<void(ProceduralCumulusParams&)> spoil;
        const char* message;
    };
    const Case cases[] = {
        {"nx = 0", [](ProceduralCumulusParams& p) { p.nx = 0; }, "nx = 0 is not in [1, 4096]"},
        {"nx = 5000", [](ProceduralCumulusParams& p) { p.nx = 5000; }, "nx = 5000 is not in [1, 4096]"},
        {"ny < 0", [](ProceduralCumulusParams& p) { p.ny = -1; }, "ny = -1 is not in [1, 4096]"},
        {"nz = 0", [](ProceduralCumulusParams& p) { p.nz = 0; }, "nz = 0"},
        {"too many cells",
         [](ProceduralCumulusParams& p)
         {
             p.nx = 4096;
             p.ny = 4096;
             p.nz = 17;
         },
         "4096 x 4096 x 17 = 285212672 cells exceeds the limit of 268435456"},
        {"sizeX = 0", [](ProceduralCumulusParams& p) { p.sizeX = 0.0; }, "sizeX = 0 m"},
        {"sizeX NaN", [](ProceduralCumulusParams& p) { p.sizeX = kNaN; }, "sizeX = nan m"},
        {"sizeY < 0", [](ProceduralCumulusParams& p) { p.sizeY = -5.0; }, "sizeY = -5 m"},
        {"sizeY Inf", [](ProceduralCumulusParams& p) { p.sizeY = kInf; }, "sizeY = inf m"},
        {"height = 0", [](ProceduralCumulusParams& p) { p.height = 0.0; }, "height = 0 m"},
        {"cell too small", [](ProceduralCumulusParams& p) { p.sizeX = 1e-5; }, "sizeX / nx = 2.5e-08 m"},
        {"cell too large",
         [](ProceduralCumulusParams& p)
         {
             p.height = 1e12;
             p.cloudTop = 1e11;
         },
         "height / nz = 20000000000 m"},
        {"base < 0", [](ProceduralCumulusParams& p) { p.cloudBase = -1.0; }, "cloudBase = -1 m"},
        {"base NaN", [](ProceduralCumulusParams& p) { p.cloudBase = kNaN; }, "cloudBase = nan m"},
        {"top = base", [](ProceduralCumulusParams& p) { p.cloudTop = p.cloudBase; },
         "cloudTop = 1500 m is not above cloudBase = 1500 m"},
        {"top > height", [](ProceduralCumulusParams& p) { p.cloudTop = 12e3; },
         "cloudTop = 12000 m is above height = 10000 m"},
        {"coverage < 0", [](ProceduralCumulusParams& p) { p.coverage = -0.1; }, "coverage = -0.1"},
        {"coverage > 1", [](ProceduralCumulusParams& p) { p.coverage = 1.1; }, "coverage = 1.1"},
        {"coverage NaN", [](ProceduralCumulusParams& p) { p.coverage = kNaN; }, "coverage = nan"},
        {"peak < 0", [](ProceduralCumulusParams& p) { p.peakExtinction = -0.01; }, "peakExtinction = -0.01"},
        {"peak > 10", [](ProceduralCumulusParams& p) { p.peakExtinction = 11.0; }, "peakExtinction = 11"},
        {"peak Inf", [](ProceduralCumulusParams& p) { p.peakExtinction = kInf; }, "peakExtinction = inf"},
        {"albedo < 0", [](ProceduralCumulusParams& p) { p.albedo = -0.5; }, "albedo = -0.5"},
        {"albedo > 1", [](ProceduralCumulusParams& p) { p.albedo = 1.001; }, "albedo = 1.001"},
        {"g > 1", [](ProceduralCumulusParams& p) { p.g = 1.5; }, "g = 1.5 is not in [-1, 1]"},
        {"g NaN", [](ProceduralCumulusParams& p) { p.g = kNaN; }, "g = nan"},
        {"share < 0", [](ProceduralCumulusParams& p) { p.smallParticleShare = -0.1; },
         "smallParticleShare = -0.1"},
        {"share > 1", [](ProceduralCumulusParams& p) { p.smallParticleShare = 2.0; },
         "smallParticleShare = 2"},
    };
    for (const Case& c : cases)
    {
        ProceduralCumulusParams p;
        c.spoil(p);
        const std::string validation = p.validate();
        EXPECT_TRUE(validation.find(c.message) != std::string::npos)
            << c.name << ": got \"" << validation << "\", expected it to contain \"" << c.message << "\"";
        std::string error = "unchanged";
        EXPECT_FALSE(makeProceduralCumulus(p, &error).valid()) << c.name;
        EXPECT_EQ(error, validation) << c.name;
        EXPECT_FALSE(makeProceduralCumulus(p).valid()) << c.name << " (no error string)";
    }
    // The limits themselves are accepted.
    ProceduralCumulusParams edge = smallParams();
    edge.cloudBase = 0.0;
    edge.cloudTop = edge.height;
    edge.coverage = 1.0;
    edge.peakExtinction = 10.0;
    edge.albedo = 1.0;
    edge.g = -1.0;
    edge.smallParticleShare = 1.0;
    EXPECT_TRUE(edge.validate().empty()) << edge.validate();
    EXPECT_TRUE(make(edge).valid());
}
