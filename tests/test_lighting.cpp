// The lighting pre-pass: analytic checks in homogeneous media, hard cases, determinism.
#include <osgClouds/LightVolume>
#include <osgClouds/reference/Numerics>
#include <osgClouds/Optics>
#include <osgClouds/ProceduralCumulus>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <vector>

using namespace osgClouds;

namespace
{
// A homogeneous box of nx * ny * nz cubic cells of size h, sigma_t sigma, the paper's
// Rayleigh + Schlick lobes with weights (0.2, 0.8).
osg::ref_ptr<CloudVolume> box(int nx, int ny, int nz, double h, float sigma, float albedo = 0.9f,
                              const osg::Vec3d& spacing = osg::Vec3d())
{
    CloudVolume::Fields f;
    osg::Vec3d sp = spacing.length2() > 0.0 ? spacing : osg::Vec3d(h, h, h);
    f.grid = VolumeGrid::uniform(nx, ny, nz, osg::Vec3d(0, 0, 0), sp);
    f.extinction.assign(f.grid.voxelCount(), sigma);
    f.albedo.assign(1, albedo);
    f.lobes = PhaseLobes::rayleighSchlick(0.8);
    f.phaseWeights.resize(f.grid.voxelCount() * 2);
    for (std::size_t i = 0; i < f.grid.voxelCount(); ++i)
    {
        f.phaseWeights[2 * i] = 0.2f;
        f.phaseWeights[2 * i + 1] = 0.8f;
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

// The box's mixture mass inside a cone of half-angle cosMax, by quadrature (independent of the
// CDFs the lighting uses).
double coneMass(double cosMax)
{
    auto p = [](double c) { return 0.2 * optics::phaseRayleigh(c) + 0.8 * optics::phaseSchlick(0.8, c); };
    double half = 0.5 * (1.0 - cosMax);
    return 2.0 * M_PI * half * integrateOverCos([&](double t) { return p(cosMax + half * (t + 1.0)); });
}

LightModel model(LightModel::Mode mode, int sampler = optics::CLOUDS_SAMPLER_SCHLICK, int n = 16)
{
    LightModel m;
    m.mode = mode;
    m.sampler = sampler;
    m.directions = n;
    return m;
}

osg::ref_ptr<LightVolume> light(const CloudVolume& v, const osg::Vec3d& sun, const LightModel& m)
{
    LightResult r = computeLight(v, sun, m);
    EXPECT_TRUE(r.error.empty()) << r.error;
    EXPECT_FALSE(r.cancelled);
    EXPECT_TRUE(r.light.valid());
    return r.light;
}

void expectAllFiniteInUnit(const LightVolume& l)
{
    for (float v : l.getRadiance())
    {
        ASSERT_TRUE(std::isfinite(v));
        ASSERT_GE(v, 0.0f);
        ASSERT_LE(v, 1.0f + 1e-6f);
    }
}

const osg::Vec3d kZenith(0, 0, 1);
} // namespace

TEST(LightingAnalytic, SingleIsBeerLambertInASlab)
{
    // Sun at the zenith over a homogeneous slab: I = exp(-sigma d), d the depth of the centre.
    const double h = 20.0;
    const float sigma = 2e-3f;
    osg::ref_ptr<CloudVolume> v = box(3, 3, 50, h, sigma);
    osg::ref_ptr<LightVolume> l = light(*v, kZenith, model(LightModel::SINGLE));
    for (int k = 0; k < 50; ++k)
    {
        double depth = (50 - k - 0.5) * h;
        EXPECT_NEAR(l->at(1, 1, k), std::exp(-sigma * depth), 1e-4 * std::exp(-sigma * depth)) << k;
    }
}

TEST(LightingAnalytic, ForwardIsItsClosedFormInASlab)
{
    // forward: I = exp(-sigma d (1 - a m_gamma)), m_gamma the phase mass in gamma = 0.09 sr.
    const double h = 20.0;
    const float sigma = 2e-3f, albedo = 0.9f;
    osg::ref_ptr<CloudVolume> v = box(3, 3, 50, h, sigma, albedo);
    LightModel m = model(LightModel::FORWARD);
    double mGamma = coneMass(1.0 - m.forwardSolidAngle / (2.0 * M_PI));
    EXPECT_GT(mGamma, 0.0);
    osg::ref_ptr<LightVolume> l = light(*v, kZenith, m);
    for (int k = 0; k < 50; ++k)
    {
        double depth = (50 - k - 0.5) * h, expected = std::exp(-sigma * depth * (1.0 - albedo * mGamma));
        EXPECT_NEAR(l->at(1, 1, k), expected, 1e-4 * expected) << k;
    }
}

TEST(LightingAnalytic, ConeIsItsClosedFormInAWideSlabForEverySampler)
{
    // Uniform light in a laterally uniform slab: exp(-sigma d (1 - a m_C)) away from the side
    // faces. Exact mixture sampling weighs every direction by m_C exactly, so it is exact at any
    // N; the other samplers' weights f/pdf vary, and their stratified estimate converges to it.
    const double h = 20.0;
    const float sigma = 2e-3f, albedo = 0.9f;
    osg::ref_ptr<CloudVolume> v = box(41, 41, 8, h, sigma, albedo);
    struct Case
    {
        int sampler, n;
    };
    for (Case cs :
         {Case{optics::CLOUDS_SAMPLER_MIXTURE, 1}, Case{optics::CLOUDS_SAMPLER_MIXTURE, 16},
          Case{optics::CLOUDS_SAMPLER_SCHLICK, 4096}, Case{optics::CLOUDS_SAMPLER_UNIFORM_CONE, 4096}})
    {
        const int sampler = cs.sampler, n = cs.n;
        LightModel m = model(LightModel::CONE, sampler, n);
        double mC = coneMass(std::cos(m.coneHalfAngleDeg * M_PI / 180.0));
        osg::ref_ptr<LightVolume> l = light(*v, kZenith, m);
        for (int k = 0; k < 8; ++k)
        {
            double depth = (8 - k - 0.5) * h, expected = std::exp(-sigma * depth * (1.0 - albedo * mC));
            EXPECT_NEAR(l->at(20, 20, k), expected, 1e-4 * expected)
                << samplerName(sampler) << " N " << n << " k " << k;
        }
    }
}

TEST(LightingAnalytic, SlantSunInASlabIsBeerLambert)
{
    // A slab lit through its top at elevation e: where the ray toward the sun leaves through the
    // top, far from the side faces, I = exp(-sigma (top - z) / sin e) exactly when the sweep runs
    // down the levels (the light field is then laterally uniform and bilinear interpolation adds
    // nothing). Cubic cells sweep vertically above 45 degrees; flat cells (dz = dx / 8, as in
    // weather grids) down to 7 degrees; at 20 degrees the rays still leave through the top.
    const double h = 10.0;
    const float sigma = 2e-3f;
    osg::ref_ptr<CloudVolume> cubic = box(64, 64, 8, h, sigma);
    osg::ref_ptr<CloudVolume> flat = box(128, 128, 64, h, sigma, 0.9f, osg::Vec3d(h, h, h / 8));
    for (double elevDeg : {90.0, 60.0, 50.0, 30.0, 20.0})
        for (double azDeg : {0.0, 35.0, 200.0})
        {
            const bool useFlat = elevDeg < 45.0;
            const CloudVolume& v = useFlat ? *flat : *cubic;
            const int nz = v.getGrid().nz;
            const double dz = v.getGrid().dz(0);
            double e = elevDeg * M_PI / 180.0, az = azDeg * M_PI / 180.0;
            osg::Vec3d sun(std::cos(e) * std::cos(az), std::cos(e) * std::sin(az), std::sin(e));
            osg::ref_ptr<LightVolume> l = light(v, sun, model(LightModel::SINGLE));
            for (int k = 0; k < nz; ++k)
            {
                double path = (80.0 - (k + 0.5) * dz) / sun.z(), expected = std::exp(-sigma * path);
                const int c = v.getGrid().nx / 2;
                EXPECT_NEAR(l->at(c, c, k), expected, 1e-4 * expected)
                    << "elev " << elevDeg << " az " << azDeg;
            }
        }
}

TEST(LightingAnalytic, SlantSunThroughAHomogeneousBox)
{
    // Any sun on a box: I = exp(-sigma l), l the distance to where the ray toward the sun leaves
    // the box. Where the exit face changes along the beam (a shadow edge running with the
    // light) bilinear interpolation diffuses the kink: with sigma h = 0.01 per cell the error
    // stays below 5 % everywhere and 0.4 % on average (measured: worst 4.6 %, at 10 degrees
    // on the line where the shadows of three faces meet).
    const double h = 10.0;
    const float sigma = 1e-3f;
    osg::ref_ptr<CloudVolume> v = box(24, 20, 16, h, sigma);
    osg::BoundingBoxd b = v->getGrid().bounds();
    for (double elevDeg : {90.0, 60.0, 30.0, 10.0, 0.0})
        for (double azDeg : {0.0, 35.0, 180.0, 270.0})
        {
            double e = elevDeg * M_PI / 180.0, az = azDeg * M_PI / 180.0;
            osg::Vec3d sun(std::cos(e) * std::cos(az), std::cos(e) * std::sin(az), std::sin(e));
            osg::ref_ptr<LightVolume> l = light(*v, sun, model(LightModel::SINGLE));
            expectAllFiniteInUnit(*l);
            double sumErr = 0.0;
            int count = 0;
            for (int k = 0; k < 16; ++k)
                for (int j = 0; j < 20; ++j)
                    for (int i = 0; i < 24; ++i)
                    {
                        osg::Vec3d x((i + 0.5) * h, (j + 0.5) * h, (k + 0.5) * h);
                        double t = 1e30;
                        for (int a = 0; a < 3; ++a)
                            if (std::fabs(sun[a]) > 1e-12)
                                t = std::min(t, ((sun[a] > 0 ? b._max[a] : b._min[a]) - x[a]) / sun[a]);
                        double expected = std::exp(-sigma * t),
                               err = std::fabs(l->at(i, j, k) - expected) / expected;
                        EXPECT_LT(err, 5e-2)
                            << "elev " << elevDeg << " az " << azDeg << " cell " << i << " " << j << " " << k;
                        sumErr += err;
                        ++count;
                    }
            EXPECT_LT(sumErr / count, 4e-3) << "elev " << elevDeg << " az " << azDeg;
        }
}

TEST(LightingHardCase, EmptyVolumeIsLitEverywhere)
{
    osg::ref_ptr<CloudVolume> v = box(6, 5, 4, 100.0, 0.0f);
    for (LightModel::Mode mode : {LightModel::SINGLE, LightModel::FORWARD, LightModel::CONE})
        for (const osg::Vec3d& sun : {kZenith, osg::Vec3d(1, 0, 0), osg::Vec3d(1, 1, 0.3)})
        {
            osg::ref_ptr<LightVolume> l = light(*v, sun, model(mode));
            for (float r : l->getRadiance())
                EXPECT_EQ(r, 1.0f) << LightModel::modeName(mode);
        }
}

TEST(LightingHardCase, ZeroCellVolume)
{
    CloudVolume::Fields f;
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REPAIR, report);
    ASSERT_TRUE(v.valid()) << report.error;
    osg::ref_ptr<LightVolume> l = light(*v, kZenith, model(LightModel::CONE));
    EXPECT_TRUE(l->getRadiance().empty());
}

TEST(LightingHardCase, ExtremelyDenseVolumeIsDarkPastTheSurfaceWithoutNaN)
{
    // sigma_t dx = 1e4 per cell: the first centre is already 5000 optical depths deep.
    osg::ref_ptr<CloudVolume> v = box(8, 8, 8, 1.0, 1e4f);
    for (LightModel::Mode mode : {LightModel::SINGLE, LightModel::FORWARD, LightModel::CONE})
    {
        osg::ref_ptr<LightVolume> l = light(*v, osg::Vec3d(0.3, 0.2, 1.0), model(mode));
        for (float r : l->getRadiance())
        {
            ASSERT_TRUE(std::isfinite(r));
            EXPECT_EQ(r, 0.0f);
        }
    }
}

TEST(LightingHardCase, SingleVoxel)
{
    // One cubic cell: the centre is half a cell from the face the sunlight enters through.
    const double h = 50.0;
    const float sigma = 0.01f;
    osg::ref_ptr<CloudVolume> v = box(1, 1, 1, h, sigma);
    for (const osg::Vec3d& sun : {kZenith, osg::Vec3d(1, 0, 0), osg::Vec3d(0, -1, 0), osg::Vec3d(1, 1, 1)})
    {
        osg::Vec3d s = sun / sun.length();
        double maxComponent = std::max({std::fabs(s.x()), std::fabs(s.y()), std::fabs(s.z())});
        double expected = std::exp(-sigma * 0.5 * h / maxComponent);
        osg::ref_ptr<LightVolume> l = light(*v, sun, model(LightModel::SINGLE));
        ASSERT_EQ(l->getRadiance().size(), 1u);
        EXPECT_NEAR(l->at(0, 0, 0), expected, 1e-5);
        for (LightModel::Mode mode : {LightModel::FORWARD, LightModel::CONE})
        {
            float r = light(*v, sun, model(mode))->at(0, 0, 0);
            EXPECT_GE(r, float(expected) - 1e-6f);
            EXPECT_LE(r, 1.0f);
        }
    }
}

TEST(LightingHardCase, AxisAlignedAndGrazingSuns)
{
    osg::ref_ptr<CloudVolume> v = makeProceduralCumulus(
        []
        {
            ProceduralCumulusParams p;
            p.nx = 24, p.ny = 20, p.nz = 10, p.sizeX = 24e3, p.sizeY = 20e3, p.seed = 3, p.coverage = 0.6;
            return p;
        }());
    ASSERT_TRUE(v.valid());
    const double tiny = std::sin(0.001 * M_PI / 180.0);
    for (const osg::Vec3d& sun :
         {osg::Vec3d(0, 0, 1), osg::Vec3d(1, 0, 0), osg::Vec3d(-1, 0, 0), osg::Vec3d(0, 1, 0),
          osg::Vec3d(0, -1, 0), osg::Vec3d(1, 0, tiny), osg::Vec3d(0.6, -0.8, 0.0), osg::Vec3d(1e-9, 0, 1)})
        for (LightModel::Mode mode : {LightModel::SINGLE, LightModel::FORWARD, LightModel::CONE})
        {
            osg::ref_ptr<LightVolume> l = light(*v, sun, model(mode));
            expectAllFiniteInUnit(*l);
        }
    // Grazing at 0, 0.001 and 0.01 degrees elevation: continuous, the difference from the
    // horizontal sun shrinking in proportion to the elevation. (Each step interpolates a
    // fraction ~ elevation of a level toward the cell above, so the difference is of order
    // steps * elevation * contrast / level thickness: about 1 % at 0.001 degrees next to a
    // dark cloud core.)
    osg::ref_ptr<LightVolume> flat = light(*v, osg::Vec3d(1, 0.2, 0.0), model(LightModel::CONE));
    auto maxDiff = [&](double elevDeg)
    {
        osg::ref_ptr<LightVolume> l =
            light(*v, osg::Vec3d(1, 0.2, std::sin(elevDeg * M_PI / 180.0)), model(LightModel::CONE));
        double m = 0.0;
        for (std::size_t i = 0; i < l->getRadiance().size(); ++i)
            m = std::max(m, double(std::fabs(l->getRadiance()[i] - flat->getRadiance()[i])));
        return m;
    };
    double d3 = maxDiff(0.001), d2 = maxDiff(0.01);
    EXPECT_GT(d2, 0.0);
    EXPECT_LT(d3, 0.2 * d2);
    EXPECT_LT(d3, 2e-2);
}

TEST(LightingHardCase, SunBelowTheHorizonGivesNoDirectLight)
{
    osg::ref_ptr<CloudVolume> v = box(4, 4, 4, 10.0, 1e-3f);
    osg::ref_ptr<LightVolume> l = light(*v, osg::Vec3d(0.5, 0, -0.1), model(LightModel::CONE));
    ASSERT_EQ(l->getRadiance().size(), 64u);
    for (float r : l->getRadiance())
        EXPECT_EQ(r, 0.0f);
}

TEST(LightingHardCase, AlbedoZeroAndOne)
{
    // Albedo 0 scatters nothing: every mode equals single. Albedo 1: more light than single.
    osg::ref_ptr<CloudVolume> black = box(9, 9, 12, 20.0, 5e-3f, 0.0f);
    osg::ref_ptr<CloudVolume> white = box(9, 9, 12, 20.0, 5e-3f, 1.0f);
    osg::Vec3d sun(0.2, 0.1, 1.0);
    osg::ref_ptr<LightVolume> s0 = light(*black, sun, model(LightModel::SINGLE));
    osg::ref_ptr<LightVolume> s1 = light(*white, sun, model(LightModel::SINGLE));
    for (LightModel::Mode mode : {LightModel::FORWARD, LightModel::CONE})
    {
        osg::ref_ptr<LightVolume> l0 = light(*black, sun, model(mode));
        osg::ref_ptr<LightVolume> l1 = light(*white, sun, model(mode));
        for (std::size_t i = 0; i < l0->getRadiance().size(); ++i)
        {
            EXPECT_NEAR(l0->getRadiance()[i], s0->getRadiance()[i], 1e-6f);
            EXPECT_GE(l1->getRadiance()[i], s1->getRadiance()[i] - 1e-6f);
            EXPECT_LE(l1->getRadiance()[i], 1.0f + 1e-6f);
        }
    }
}

TEST(LightingHardCase, OneDirection)
{
    osg::ref_ptr<CloudVolume> v = box(9, 9, 9, 20.0, 5e-3f);
    for (int sampler : {optics::CLOUDS_SAMPLER_UNIFORM_CONE, optics::CLOUDS_SAMPLER_SCHLICK,
                        optics::CLOUDS_SAMPLER_MIXTURE})
        expectAllFiniteInUnit(*light(*v, osg::Vec3d(0.4, 0.3, 0.8), model(LightModel::CONE, sampler, 1)));
}

TEST(Lighting, DownsampledLightMatchesTheAnalyticSlab)
{
    const double h = 20.0;
    const float sigma = 2e-3f;
    osg::ref_ptr<CloudVolume> v = box(8, 8, 40, h, sigma);
    LightModel m = model(LightModel::SINGLE);
    m.downsample = 4;
    osg::ref_ptr<LightVolume> l = light(*v, kZenith, m);
    ASSERT_EQ(l->getGrid().nz, 10);
    ASSERT_EQ(l->getGrid().nx, 2);
    for (int k = 0; k < 10; ++k)
    {
        double depth = (10 - k - 0.5) * 4 * h;
        EXPECT_NEAR(l->at(1, 1, k), std::exp(-sigma * depth), 1e-4 * std::exp(-sigma * depth));
    }
}

TEST(Lighting, DeterministicAndIndependentOfThreads)
{
    osg::ref_ptr<CloudVolume> v = makeProceduralCumulus(
        []
        {
            ProceduralCumulusParams p;
            p.nx = 40, p.ny = 32, p.nz = 12, p.sizeX = 40e3, p.sizeY = 32e3, p.seed = 5;
            return p;
        }());
    LightModel a = model(LightModel::CONE, optics::CLOUDS_SAMPLER_MIXTURE, 8);
    a.threads = 1;
    LightModel b = a;
    b.threads = 2;
    osg::Vec3d sun(0.5, 0.3, 0.6);
    EXPECT_EQ(light(*v, sun, a)->getRadiance(), light(*v, sun, b)->getRadiance());
    EXPECT_EQ(light(*v, sun, b)->getRadiance(), light(*v, sun, b)->getRadiance());
}

TEST(Lighting, ModesAreOrderedOnARealField)
{
    // Forward and cone scattering only add light to the direct beam.
    osg::ref_ptr<CloudVolume> v = makeProceduralCumulus(
        []
        {
            ProceduralCumulusParams p;
            p.nx = 40, p.ny = 32, p.nz = 12, p.sizeX = 40e3, p.sizeY = 32e3, p.seed = 5;
            return p;
        }());
    osg::Vec3d sun(0.5, 0.3, 0.6);
    osg::ref_ptr<LightVolume> s = light(*v, sun, model(LightModel::SINGLE));
    osg::ref_ptr<LightVolume> f = light(*v, sun, model(LightModel::FORWARD));
    osg::ref_ptr<LightVolume> c = light(*v, sun, model(LightModel::CONE));
    double sumS = 0, sumF = 0, sumC = 0;
    for (std::size_t i = 0; i < s->getRadiance().size(); ++i)
    {
        EXPECT_GE(f->getRadiance()[i], s->getRadiance()[i] - 1e-6f);
        EXPECT_GE(c->getRadiance()[i], s->getRadiance()[i] * 0.999f - 1e-6f);
        sumS += s->getRadiance()[i], sumF += f->getRadiance()[i], sumC += c->getRadiance()[i];
    }
    EXPECT_GT(sumF, sumS);
    EXPECT_GT(sumC, sumS);
}

TEST(Lighting, CancelledBeforeTheFirstSlab)
{
    osg::ref_ptr<CloudVolume> v = box(8, 8, 8, 10.0, 1e-3f);
    std::atomic<bool> cancel(true);
    LightResult r = computeLight(*v, kZenith, model(LightModel::CONE), &cancel);
    EXPECT_TRUE(r.cancelled);
    EXPECT_FALSE(r.light.valid());
}

TEST(Lighting, BadInputsAreRefusedWithAMessage)
{
    osg::ref_ptr<CloudVolume> v = box(2, 2, 2, 10.0, 1e-3f);
    struct Case
    {
        LightModel m;
        osg::Vec3d sun;
        const char* needle;
    };
    LightModel ok;
    LightModel badN = ok, badCone = ok, badSampler = ok, badDown = ok, badGamma = ok;
    badN.directions = 0;
    badCone.coneHalfAngleDeg = 90.0;
    badSampler.sampler = optics::CLOUDS_SAMPLER_RAYLEIGH;
    badDown.downsample = 0;
    badGamma.mode = LightModel::FORWARD;
    badGamma.forwardSolidAngle = -1.0;
    for (const Case& c :
         {Case{badN, kZenith, "directions"}, Case{badCone, kZenith, "coneHalfAngleDeg"},
          Case{badSampler, kZenith, "sampler"}, Case{badDown, kZenith, "downsample"},
          Case{badGamma, kZenith, "forwardSolidAngle"}, Case{ok, osg::Vec3d(0, 0, 0), "sun direction"},
          Case{ok, osg::Vec3d(std::nan(""), 0, 1), "sun direction"}})
    {
        LightResult r = computeLight(*v, c.sun, c.m);
        EXPECT_FALSE(r.light.valid());
        EXPECT_NE(r.error.find(c.needle), std::string::npos) << r.error;
    }
}
