// The scattered light of the light volume (LightModel::photons, ReferenceRenderer item 5c): the
// photons against the path tracer on a thick slab, a pattern that moves smoothly with the sun,
// results independent of the thread count, and refused settings.
#include <osgClouds/CloudEffects>
#include <osgClouds/LightVolume>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/reference/ReferenceRenderer>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <cmath>

using namespace osgClouds;

namespace
{
// A wide homogeneous slab (40 km x 40 km, 1 km thick, 12.5 m levels) of optical depth tau, the
// field's Rayleigh 5 % + Schlick k 0.98 lobes.
osg::ref_ptr<CloudVolume> slab(double tau, float albedo, int nz = 80)
{
    CloudVolume::Fields f;
    const double W = 40000.0, H = 1000.0;
    f.grid = VolumeGrid::uniform(40, 40, nz, osg::Vec3d(-W / 2, -W / 2, 1000.0),
                                 osg::Vec3d(W / 40, W / 40, H / nz));
    f.extinction.assign(f.grid.voxelCount(), float(tau / H));
    f.albedo.assign(f.grid.voxelCount(), albedo);
    f.lobes = PhaseLobes::rayleighSchlick(0.98);
    f.phaseWeights.resize(f.grid.voxelCount() * 2);
    for (std::size_t i = 0; i < f.grid.voxelCount(); ++i)
    {
        f.phaseWeights[2 * i] = 0.05f;
        f.phaseWeights[2 * i + 1] = 0.95f;
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

const osg::Vec3d kSun60(0.5, 0.0, std::sqrt(3.0) / 2.0);

// Straight down onto the slab's centre, 10 km of it in view (10 photon columns a side).
ReferenceCamera nadir(int size)
{
    ReferenceCamera c;
    c.center = osg::Vec3d(0, 0, 2000.0);
    c.eye = osg::Vec3d(0, 0, 30000.0);
    c.up = osg::Vec3d(0, 1, 0);
    c.fovyDeg = 20.0;
    c.width = c.height = size;
    return c;
}

double mean(const std::vector<float>& v)
{
    double s = 0.0;
    for (float x : v)
        s += x;
    return s / double(v.size());
}

LightModel photonModel(int photons)
{
    LightModel m;
    m.mode = LightModel::SINGLE;
    m.photons = photons;
    return m;
}

double relativeRms(const std::vector<float>& a, const std::vector<float>& b)
{
    double d = 0.0, s = 0.0;
    for (std::size_t k = 0; k < a.size(); k += 4) // the fluence
    {
        d += (double(a[k]) - b[k]) * (double(a[k]) - b[k]);
        s += double(b[k]) * b[k];
    }
    return std::sqrt(d / s);
}
} // namespace

// A slab of optical depth 30 seen straight down under a 60 degree sun: the reflectance the view
// pass draws with the photons agrees with the path tracer's (full multiple scattering, the same
// medium: the slab is constant, so the trilinear and the constant reconstruction coincide).
// Without the photons it is a small part of it.
TEST(ScatteredLight, AThickSlabReflectsWhatThePathTracerReflects)
{
    osg::ref_ptr<CloudVolume> v = slab(30.0, 0.999f);
    LightResult lit = computeLight(*v, kSun60, photonModel(1 << 17));
    ASSERT_TRUE(lit.error.empty()) << lit.error;
    ASSERT_TRUE(lit.light->hasScattered());
    const ScatteredLight& sc = lit.light->getScattered();
    EXPECT_EQ(sc.photons, 1u << 17);
    EXPECT_EQ(sc.capped, 0u);
    // The beam loses nearly all it brings to scattering: mu0 times the slab's area, less what
    // the slab's sides let out (the sun is 30 degrees from the vertical over 40 km).
    EXPECT_NEAR(sc.emitted / (0.5 * std::sqrt(3.0) * 40000.0 * 40000.0), 1.0, 0.03);

    RenderSettings rs;
    rs.steps = 256;
    const ReferenceCamera cam = nadir(12);
    const double view = mean(renderReference(*v, *lit.light, cam, rs).radiance);
    osg::ref_ptr<LightVolume> direct = new LightVolume(lit.light->getGrid(), lit.light->getRadiance(),
                                                       lit.light->getSunDirection(), lit.light->getModel());
    const double single = mean(renderReference(*v, *direct, cam, rs).radiance);

    PathTracerSettings ps;
    ps.paths = 160;
    ps.seed = 5;
    const ReferenceImage pt = pathTraceImage(*v, kSun60, cam, ps);
    ASSERT_TRUE(pt.error.empty()) << pt.error;
    double sum = 0.0, var = 0.0;
    for (std::size_t k = 0; k < pt.radiance.size(); ++k)
    {
        sum += pt.radiance[k];
        var += double(pt.stdError[k]) * pt.stdError[k];
    }
    const double traced = sum / double(pt.radiance.size());
    const double se = std::sqrt(var) / double(pt.radiance.size());
    const double mu0 = kSun60.z();
    std::printf("[ slab ] pi L / mu0: view pass %.4f (direct alone %.4f), path tracer %.4f +- %.4f\n",
                M_PI * view / mu0, M_PI * single / mu0, M_PI * traced / mu0, M_PI * se / mu0);
    EXPECT_LT(se / traced, 0.03) << "the tracer's own noise";
    // The model of the field (two flights about the beam, a P1 rest) is 1.09x here, resolved
    // (80 levels); 0.93x on the physics suite's 8 levels (osgclouds_bench physics --views slab).
    EXPECT_NEAR(view / traced, 1.0, 0.12);
    EXPECT_LT(single / traced, 0.5);
}

// The photons are the same every relight: a sun moved by 0.2 degrees changes the fluence by far
// less than another photon pattern (a new seed) does, so a moving sun does not flicker.
TEST(ScatteredLight, ASmallSunStepChangesItSmoothly)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    const LightModel m = photonModel(1 << 14);
    LightModel other = m;
    other.photonSeed = 2;
    const double a = 60.0 * M_PI / 180.0, b = 60.2 * M_PI / 180.0;
    const osg::Vec3d sunB(std::cos(b), 0.0, std::sin(b));
    const LightResult base = computeLight(*v, osg::Vec3d(std::cos(a), 0, std::sin(a)), m);
    const std::vector<float>& keep = base.light->getScattered().moments;
    const double step = relativeRms(computeLight(*v, sunB, m).light->getScattered().moments, keep);
    const double reseed = relativeRms(
        computeLight(*v, osg::Vec3d(std::cos(a), 0, std::sin(a)), other).light->getScattered().moments, keep);
    std::printf("[ flicker ] fluence RMS change: sun step 0.2 deg %.4f, new photon seed %.4f\n", step,
                reseed);
    EXPECT_GT(reseed, 0.0);
    EXPECT_LT(step, 0.25 * reseed);
}

// The photons' result does not depend on the number of threads.
TEST(ScatteredLight, IsTheSameOnAnyNumberOfThreads)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    LightModel one = photonModel(1 << 13);
    one.threads = 1;
    LightModel three = one;
    three.threads = 3;
    const LightResult a = computeLight(*v, kSun60, one);
    const LightResult b = computeLight(*v, kSun60, three);
    EXPECT_EQ(a.light->getScattered().moments, b.light->getScattered().moments);
    EXPECT_EQ(a.light->getScattered().collisions, b.light->getScattered().collisions);
}

// Albedo flows into the term: a less white cloud scatters less light out again.
TEST(ScatteredLight, LessAlbedoLessScatteredLight)
{
    const LightModel m = photonModel(1 << 13);
    const double white =
        mean(computeLight(*slab(10.0, 0.9999f, 20), kSun60, m).light->getScattered().moments);
    const double grey = mean(computeLight(*slab(10.0, 0.9f, 20), kSun60, m).light->getScattered().moments);
    EXPECT_LT(grey, 0.6 * white);
}

TEST(ScatteredLight, NightGivesZerosAndCancelStops)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    const LightResult night = computeLight(*v, osg::Vec3d(0.3, 0.0, -0.2), photonModel(1 << 12));
    ASSERT_TRUE(night.light.valid());
    ASSERT_TRUE(night.light->hasScattered());
    for (float x : night.light->getScattered().moments)
        ASSERT_EQ(x, 0.0f);
    std::atomic<bool> cancel{true};
    const LightResult stopped = computeLight(*v, kSun60, photonModel(1 << 16), &cancel);
    EXPECT_TRUE(stopped.cancelled);
    EXPECT_FALSE(stopped.light.valid());
}

TEST(ScatteredLight, BadSettingsAreRefusedByName)
{
    LightModel m;
    m.photons = -1;
    EXPECT_NE(m.validate().find("photons = -1"), std::string::npos) << m.validate();
    m.photons = (1 << 26) + 1;
    EXPECT_NE(m.validate().find("photons"), std::string::npos);
    m.photons = 10;
    m.photonDownsample = 65;
    EXPECT_NE(m.validate().find("photonDownsample = 65"), std::string::npos) << m.validate();
    m.photonDownsample = 0;
    m.photonSmoothing = 9;
    EXPECT_NE(m.validate().find("photonSmoothing = 9"), std::string::npos) << m.validate();
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    EXPECT_FALSE(computeLight(*v, kSun60, m).error.empty());
}

// The default preset carries the photons; the paper's modes are as published, without; the
// effect off (CloudEffects::multipleScattering) leaves them out.
TEST(ScatteredLight, TheDefaultPresetUsesItThePapersModesDoNot)
{
    for (const std::string& name : CloudMode::presetNames())
    {
        CloudMode m;
        ASSERT_TRUE(CloudMode::preset(name, m));
        const bool product = name == "default" || name == "naive";
        EXPECT_EQ(m.lightModel.photons > 0, product) << name;
        EXPECT_EQ(m.renderSettings.msOctaves, name == "octaves" ? 3 : 0) << name;
    }
}

// A uniform density grid keeps a uniform photon grid even where the factor does not divide its
// level count: a non-uniform one would switch the whole view pass to walking its levels
// (CLOUDS_NONUNIFORM_Z), which cost the 400 x 400 x 50 field twice the frame time at factor 4.
TEST(ScatteredLight, AUniformGridGetsAUniformPhotonGrid)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    LightModel m = photonModel(1 << 10);
    m.photonDownsample = 3;
    const LightResult r = computeLight(*v, kSun60, m);
    const VolumeGrid& g = r.light->getScattered().grid;
    EXPECT_EQ(g.nz, 7);
    EXPECT_TRUE(g.isUniformZ());
    EXPECT_DOUBLE_EQ(g.zLevels.back(), v->getGrid().zLevels.back());
    EXPECT_EQ(g.nx, 14);
}

// A pass of smoothing takes the noise between two photon patterns down, and leaves the total
// fluence of a slab (the energy tallied) within a percent.
TEST(ScatteredLight, SmoothingLowersTheNoiseAndKeepsTheEnergy)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    LightModel a = photonModel(1 << 13), b = a;
    b.photonSeed = 2;
    const double raw = relativeRms(computeLight(*v, kSun60, a).light->getScattered().moments,
                                   computeLight(*v, kSun60, b).light->getScattered().moments);
    a.photonSmoothing = b.photonSmoothing = 1;
    const LightResult sa = computeLight(*v, kSun60, a);
    const double smooth = relativeRms(sa.light->getScattered().moments,
                                      computeLight(*v, kSun60, b).light->getScattered().moments);
    std::printf("[ smoothing ] noise between two patterns: raw %.3f, one pass %.3f\n", raw, smooth);
    EXPECT_LT(smooth, 0.5 * raw);
    a.photonSmoothing = 0;
    const double before = mean(computeLight(*v, kSun60, a).light->getScattered().moments);
    EXPECT_NEAR(mean(sa.light->getScattered().moments) / before, 1.0, 0.01);
}

// The second block: the first two flights after the beam, as the view pass draws them (lobes
// about the beam). Their fluences are parts of the whole; the first flight leaves along the beam
// with at least the phase's mean cosine (0.95 of a Schlick lobe, k 0.98, and 0.05 of Rayleigh,
// mean 0), the second with less, but more than its square.
TEST(ScatteredLight, TheFirstTwoFlightsLeaveAlongTheBeam)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.999f, 20);
    const LightResult lit = computeLight(*v, kSun60, photonModel(1 << 15));
    ASSERT_TRUE(lit.error.empty()) << lit.error;
    const ScatteredLight& sc = lit.light->getScattered();
    const std::size_t n = sc.grid.voxelCount();
    ASSERT_EQ(sc.moments.size(), n * 4 * ScatteredLight::kBlocks);
    const float* fl = sc.flights();
    ASSERT_EQ(fl, sc.moments.data() + n * 4);
    double phi = 0.0, phi1 = 0.0, phi1g = 0.0, phi2 = 0.0, phi2g = 0.0;
    for (std::size_t c = 0; c < n; ++c)
    {
        EXPECT_LE(double(fl[4 * c]) + fl[4 * c + 2], double(sc.moments[4 * c]) * (1.0 + 1e-5) + 1e-12);
        phi += sc.moments[4 * c];
        phi1 += fl[4 * c];
        phi1g += fl[4 * c + 1];
        phi2 += fl[4 * c + 2];
        phi2g += fl[4 * c + 3];
    }
    const double g = 0.95 * schlickGFromK(0.98);
    std::printf("[ flights ] phi_1 / phi %.3f, phi_2 / phi %.3f, g_1 %.3f, g_2 %.3f (phase %.3f)\n",
                phi1 / phi, phi2 / phi, phi1g / phi1, phi2g / phi2, g);
    EXPECT_GT(phi1 / phi, 0.02);
    EXPECT_GT(phi2 / phi, 0.02);
    // Weighted by track length: the flights back up out of the slab are cut short, so the
    // first flight's mean cosine is at least the phase's; each flight turns further from it.
    EXPECT_GT(phi1g / phi1, g - 0.02);
    EXPECT_LT(phi1g / phi1, 1.0);
    EXPECT_LT(phi2g / phi2, phi1g / phi1);
    EXPECT_GT(phi2g / phi2, g * g - 0.02);
}

// Averaging a relight's scattered light with the light before it: a running mean of the lights
// so far, then an exponential one of weight 1 / maxLights; refused (fresh unchanged) for another
// grid, another model or a sun beyond maxDegrees. On the slab, the light averaged over a few
// small sun steps stays as close to each step's own as the steps are to each other, and is
// closer to the converged light than one relight's.
TEST(ScatteredLight, AveragingOverSmallSunStepsIsARunningMeanAndRefusesWhatDiffers)
{
    osg::ref_ptr<CloudVolume> v = slab(10.0, 0.99f, 20);
    const LightModel m = photonModel(1 << 12);
    auto sunAt = [](double deg)
    {
        const double a = deg * M_PI / 180.0;
        return osg::Vec3d(std::cos(a), 0.0, std::sin(a));
    };
    ScatteredLight avg = computeLight(*v, sunAt(60.0), m).light->getScattered();
    ASSERT_FALSE(avg.empty());
    EXPECT_EQ(avg.lights, 1);
    for (int step = 1; step <= 5; ++step)
    {
        ScatteredLight fresh = computeLight(*v, sunAt(60.0 + 0.2 * step), m).light->getScattered();
        const ScatteredLight own = fresh;
        LightModel threaded = m;
        threaded.threads = 1; // another thread count is the same model
        ASSERT_TRUE(averageScattered(fresh, sunAt(60.0 + 0.2 * step), threaded, avg,
                                     sunAt(60.0 + 0.2 * (step - 1)), m, 4, 2.0));
        const int lights = std::min(step + 1, 4);
        EXPECT_EQ(fresh.lights, lights);
        const float w = float(1.0 / lights);
        double changed = 0.0;
        for (std::size_t i = 0; i < fresh.moments.size(); ++i)
        {
            const float expected = avg.moments[i] + w * (own.moments[i] - avg.moments[i]);
            ASSERT_NEAR(fresh.moments[i], expected, 1e-6f * std::max(1.0f, std::abs(expected))) << i;
            changed += std::abs(double(fresh.moments[i]) - double(own.moments[i]));
        }
        EXPECT_GT(changed, 0.0) << "the average is the fresh light itself";
        avg = fresh;
    }
    // Refused: a sun beyond maxDegrees, another model, another grid, maxLights 1, a sun below the
    // horizon on either side (its light is zeros, not a sweep).
    ScatteredLight fresh = computeLight(*v, sunAt(63.0), m).light->getScattered();
    const std::vector<float> own = fresh.moments;
    EXPECT_FALSE(averageScattered(fresh, sunAt(63.0), m, avg, sunAt(61.0), m, 4, 1.5));
    EXPECT_FALSE(averageScattered(fresh, sunAt(63.0), m, avg, osg::Vec3d(1.0, 0.0, -0.01), m, 4, 180.0));
    EXPECT_FALSE(averageScattered(fresh, osg::Vec3d(1.0, 0.0, -0.01), m, avg, sunAt(63.0), m, 4, 180.0));
    LightModel other = m;
    other.photonSeed = 7;
    EXPECT_FALSE(averageScattered(fresh, sunAt(63.0), other, avg, sunAt(62.0), m, 4, 2.0));
    EXPECT_FALSE(averageScattered(fresh, sunAt(63.0), m, avg, sunAt(62.0), m, 1, 2.0));
    ScatteredLight coarse = computeLight(*slab(10.0, 0.99f, 10), sunAt(62.0), m).light->getScattered();
    EXPECT_FALSE(averageScattered(fresh, sunAt(63.0), m, coarse, sunAt(62.0), m, 4, 2.0));
    EXPECT_EQ(fresh.moments, own);
    EXPECT_EQ(fresh.lights, 1);
}
