// The CPU view pass (ReferenceRenderer): exactness of the step formula for constant fields, rays
// that miss, field sampling (non-uniform z levels, a coarse light grid), jitter, determinism,
// early exit and bad inputs.
#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/PathTracer>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/Random>
#include <osgClouds/ReferenceRenderer>

#include "support/TestScenes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace
{
const double kSchlickK = 0.8;
const float kW0 = 0.2f; // Rayleigh weight
const float kW1 = 0.8f; // Schlick weight

/** A volume on grid with per-cell extinction, albedo and two lobe weights (Rayleigh, Schlick k). */
osg::ref_ptr<CloudVolume> makeVolume(const VolumeGrid& grid, const std::vector<float>& sigma,
                                     const std::vector<float>& albedo, const std::vector<float>& w0,
                                     const std::vector<float>& w1, double k = kSchlickK)
{
    CloudVolume::Fields f;
    f.grid = grid;
    f.extinction = sigma;
    f.albedo = albedo;
    f.lobes = PhaseLobes::rayleighSchlick(k);
    const std::size_t n = grid.voxelCount();
    f.phaseWeights.resize(2 * n);
    for (std::size_t c = 0; c < n; ++c)
    {
        f.phaseWeights[2 * c] = w0.size() == 1 ? w0[0] : w0[c];
        f.phaseWeights[2 * c + 1] = w1.size() == 1 ? w1[0] : w1[c];
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** A homogeneous box of nx * ny * nz cells of size h (levels, when given, replace the z spacing). */
osg::ref_ptr<CloudVolume> homogeneous(int nx, int ny, int nz, double h, float sigma, float albedo,
                                      const std::vector<double>& levels = {})
{
    VolumeGrid g = VolumeGrid::uniform(nx, ny, nz, osg::Vec3d(0, 0, 0), osg::Vec3d(h, h, h));
    if (!levels.empty())
        g.zLevels = levels;
    return makeVolume(g, std::vector<float>(g.voxelCount(), sigma), {albedo}, {kW0}, {kW1});
}

osg::ref_ptr<LightVolume> uniformLight(const VolumeGrid& grid, float value, const osg::Vec3d& sun)
{
    return new LightVolume(grid, std::vector<float>(grid.voxelCount(), value), sun, LightModel());
}

double mixturePhase(double w0, double w1, double cosTheta, double k = kSchlickK)
{
    return (w0 * optics::phaseRayleigh(cosTheta) + w1 * optics::phaseSchlick(k, cosTheta)) / (w0 + w1);
}

RenderSettings settings(int steps, bool jitter = false, int threads = 0)
{
    RenderSettings s;
    s.steps = steps;
    s.jitter = jitter;
    s.threads = threads;
    return s;
}

/** Piecewise-linear interpolation through (xs, ys), clamped to the end values. */
double interp(const std::vector<double>& xs, const std::vector<double>& ys, double x)
{
    if (x <= xs.front())
        return ys.front();
    if (x >= xs.back())
        return ys.back();
    std::size_t i = std::size_t(std::upper_bound(xs.begin(), xs.end(), x) - xs.begin()) - 1;
    const double t = (x - xs[i]) / (xs[i + 1] - xs[i]);
    return ys[i] + t * (ys[i + 1] - ys[i]);
}

/** A small procedural cloud (about 3 km across) and its single-scattering light. */
struct SmallCloud
{
    osg::ref_ptr<CloudVolume> volume;
    osg::ref_ptr<LightVolume> light;
    ReferenceCamera camera;
};

SmallCloud smallCloud(LightModel::Mode mode = LightModel::SINGLE)
{
    SmallCloud c;
    c.volume = testscenes::smallCloudVolume();
    LightModel m;
    m.mode = mode;
    LightResult r = computeLight(*c.volume, osg::Vec3d(0.5, 0.3, 0.6), m);
    EXPECT_TRUE(r.error.empty()) << r.error;
    c.light = r.light;
    c.camera = testscenes::outsideCamera(32, 24);
    return c;
}

double maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b)
{
    double d = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i)
        d = std::max(d, std::abs(double(a[i]) - double(b[i])));
    return d;
}

double maxOf(const std::vector<float>& a)
{
    return a.empty() ? 0.0 : double(*std::max_element(a.begin(), a.end()));
}

const osg::Vec3d kSun = osg::Vec3d(0.3, -0.4, 0.8) / osg::Vec3d(0.3, -0.4, 0.8).length();
} // namespace

TEST(ReferenceRenderer, EmptyVolumeIsTransparent)
{
    osg::ref_ptr<CloudVolume> v = homogeneous(6, 5, 4, 100.0, 0.0f, 0.9f);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), 1.0f, kSun);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(300, -1000, 200);
    cam.center = osg::Vec3d(300, 250, 200);
    cam.width = 16;
    cam.height = 12;
    RenderSettings s = settings(64);
    s.ambient = 0.3; // no extinction, nothing scatters even the sky
    RenderedImage img = renderReference(*v, *l, cam, s);
    ASSERT_TRUE(img.error.empty()) << img.error;
    ASSERT_EQ(img.radiance.size(), 16u * 12u);
    for (std::size_t i = 0; i < img.radiance.size(); ++i)
    {
        EXPECT_EQ(img.radiance[i], 0.0f);
        EXPECT_EQ(img.alpha[i], 0.0f);
    }

    // A grid without cells: every ray misses, and that is not an error.
    CloudVolume::Fields f;
    f.grid.nx = f.grid.ny = f.grid.nz = 0;
    f.albedo = {1.0f};
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> none = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(none.valid()) << report.error;
    osg::ref_ptr<LightVolume> noLight = uniformLight(none->getGrid(), 1.0f, kSun);
    img = renderReference(*none, *noLight, cam, s);
    ASSERT_TRUE(img.error.empty()) << img.error;
    EXPECT_EQ(maxOf(img.radiance), 0.0);
    EXPECT_EQ(maxOf(img.alpha), 0.0);
}

TEST(ReferenceRenderer, HomogeneousAxisRaysAreExactForAnyStepCount)
{
    const float sigma = 0.003f, albedo = 0.9f, L = 0.7f;
    // Uniform and non-uniform z levels: for constant fields neither may matter.
    const std::vector<std::vector<double>> levelSets = {{}, {0.0, 40.0, 100.0, 250.0, 400.0}};
    for (const std::vector<double>& levels : levelSets)
    {
        osg::ref_ptr<CloudVolume> v = homogeneous(8, 6, 4, 100.0, sigma, albedo, levels);
        osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), L, kSun);
        struct AxisRay
        {
            osg::Vec3d origin, dir;
            double length;
        };
        // Box [0, 800] x [0, 600] x [0, 400] m; the last ray starts inside the box.
        const AxisRay rays[] = {{{-250, 310, 170}, {1, 0, 0}, 800.0},
                                {{410, 900, 230}, {0, -1, 0}, 600.0},
                                {{123, 321, -50}, {0, 0, 1}, 400.0},
                                {{400, 300, 200}, {1, 0, 0}, 400.0}};
        for (double ambient : {0.0, 0.05})
            for (int steps : {1, 2, 3, 17, 128, 4096})
                for (const AxisRay& ray : rays)
                {
                    RenderSettings s = settings(steps);
                    s.ambient = ambient;
                    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, s);
                    ASSERT_TRUE(r->valid()) << r->getError();
                    const ViewRayResult got = r->marchRay(ray.origin, ray.dir);
                    const double alpha = 1.0 - std::exp(-double(sigma) * ray.length);
                    const double cosTheta = kSun * ray.dir;
                    const double S =
                        double(albedo) * (mixturePhase(kW0, kW1, cosTheta) * double(L) + ambient);
                    ASSERT_TRUE(got.hit);
                    EXPECT_EQ(got.steps, steps);
                    EXPECT_NEAR(got.t1 - got.t0, ray.length, 1e-9);
                    EXPECT_NEAR(got.alpha, alpha, 1e-5 * alpha) << "steps " << steps;
                    EXPECT_NEAR(got.radiance, S * alpha, 1e-5 * S * alpha) << "steps " << steps;
                }
    }

    // Through the image path: a 1 x 1 camera's only ray is its view axis.
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 6, 4, 100.0, sigma, albedo);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), L, kSun);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-250, 310, 170);
    cam.center = osg::Vec3d(0, 310, 170);
    cam.width = cam.height = 1;
    for (bool jitter : {false, true})
    {
        RenderedImage img = renderReference(*v, *l, cam, settings(5, jitter));
        ASSERT_TRUE(img.error.empty()) << img.error;
        const double alpha = 1.0 - std::exp(-double(sigma) * 800.0);
        const double S = double(albedo) * mixturePhase(kW0, kW1, kSun.x()) * double(L);
        EXPECT_NEAR(img.alpha[0], alpha, 1e-5 * alpha);
        EXPECT_NEAR(img.radiance[0], S * alpha, 1e-5 * S * alpha);
    }
}

TEST(ReferenceRenderer, RaysThatMissGiveNothing)
{
    osg::ref_ptr<CloudVolume> v = homogeneous(4, 4, 4, 100.0, 0.01f, 1.0f);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), 1.0f, kSun);
    RenderSettings s = settings(32);
    s.ambient = 1.0;
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, s);
    ASSERT_TRUE(r->valid()) << r->getError();
    const struct
    {
        osg::Vec3d origin, dir;
    } misses[] = {
        {{-100, 200, 200}, {-1, 0, 0}},                            // points away
        {{-100, 200, 401}, {1, 0, 0}},                             // parallel, above the box
        {{-100, -100, 200}, osg::Vec3d(1, -0.1, 0) / 1.004987562}, // passes beside it
        {{500, 200, 200}, {1, 0, 0}},                              // starts behind it
    };
    for (const auto& m : misses)
    {
        const ViewRayResult got = r->marchRay(m.origin, m.dir);
        EXPECT_FALSE(got.hit);
        EXPECT_EQ(got.radiance, 0.0);
        EXPECT_EQ(got.alpha, 0.0);
        EXPECT_EQ(got.steps, 0);
    }
    // A camera that sees the box in the middle of its image: the corners miss.
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(200, -2000, 200);
    cam.center = osg::Vec3d(200, 200, 200);
    cam.fovyDeg = 60.0;
    cam.width = 20;
    cam.height = 20;
    RenderedImage img = r->render(cam);
    ASSERT_TRUE(img.error.empty()) << img.error;
    for (std::size_t k : {std::size_t(0), std::size_t(19), std::size_t(380), std::size_t(399)})
    {
        EXPECT_EQ(img.radiance[k], 0.0f);
        EXPECT_EQ(img.alpha[k], 0.0f);
    }
    EXPECT_GT(img.alpha[10 * 20 + 10], 0.9f);
}

TEST(ReferenceRenderer, NonUniformLevelsSampledThroughLevelCentres)
{
    // Fields that vary only in z, on levels of very different thickness.
    const std::vector<double> levels = {0.0, 50.0, 150.0, 350.0, 450.0, 1000.0};
    const std::vector<double> centres = {25.0, 100.0, 250.0, 400.0, 725.0};
    const std::vector<double> sigmaK = {0.001, 0.004, 0.002, 0.006, 0.003};
    const std::vector<double> albedoK = {0.5, 0.9, 0.7, 1.0, 0.6};
    const std::vector<double> w0K = {1.0, 0.0, 0.5, 0.2, 0.9};
    const std::vector<double> w1K = {0.0, 2.0, 0.5, 0.3, 0.1};
    VolumeGrid g = VolumeGrid::uniform(4, 3, 5, osg::Vec3d(0, 0, 0), osg::Vec3d(100, 100, 100));
    g.zLevels = levels;
    std::vector<float> sigma, albedo, w0, w1;
    for (int k = 0; k < g.nz; ++k)
        for (int c = 0; c < g.nx * g.ny; ++c)
        {
            sigma.push_back(float(sigmaK[k]));
            albedo.push_back(float(albedoK[k]));
            w0.push_back(float(w0K[k]));
            w1.push_back(float(w1K[k]));
        }
    osg::ref_ptr<CloudVolume> v = makeVolume(g, sigma, albedo, w0, w1);
    const osg::Vec3d sun = osg::Vec3d(1, 0, 1) / std::sqrt(2.0);
    osg::ref_ptr<LightVolume> l = uniformLight(g, 1.0f, sun);
    for (int steps : {1, 5})
    {
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, settings(steps));
        ASSERT_TRUE(r->valid()) << r->getError();
        // Below the first centre, between every pair, on the faces, above the last centre.
        for (double z :
             {0.0, 10.0, 25.0, 60.0, 100.0, 180.0, 249.0, 300.0, 400.0, 500.0, 725.0, 900.0, 1000.0})
        {
            const double s = interp(centres, sigmaK, z), a = interp(centres, albedoK, z);
            const double b0 = interp(centres, w0K, z), b1 = interp(centres, w1K, z);
            // Along +x and -x (cos_theta = +-1/sqrt 2): horizontal, so the fields are constant.
            for (double sign : {1.0, -1.0})
            {
                const osg::Vec3d origin(sign > 0 ? -50.0 : 450.0, 170.0, z);
                const ViewRayResult got = r->marchRay(origin, osg::Vec3d(sign, 0, 0));
                ASSERT_TRUE(got.hit) << "z " << z;
                const double alpha = 1.0 - std::exp(-s * 400.0);
                const double S = a * mixturePhase(b0, b1, sign * sun.x());
                EXPECT_NEAR(-std::log(1.0 - got.alpha) / 400.0, s, 1e-6 * s) << "z " << z;
                EXPECT_NEAR(got.radiance / got.alpha, S, 1e-5 * S) << "z " << z << " sign " << sign;
                EXPECT_NEAR(got.alpha, alpha, 1e-6);
            }
        }
    }
}

TEST(ReferenceRenderer, CoarseLightSampledByWorldPosition)
{
    // Density 8 x 8 x 6 cells of 100 m; light 4 x 4 x 3 cells of 200 m over the same box, varying
    // in x and z.
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 8, 6, 100.0, 0.002f, 0.8f);
    VolumeGrid lg = VolumeGrid::uniform(4, 4, 3, osg::Vec3d(0, 0, 0), osg::Vec3d(200, 200, 200));
    std::vector<float> radiance(lg.voxelCount());
    auto lightAt = [](int i, int k) { return 0.1 + 0.2 * i + 0.05 * k; };
    for (int k = 0; k < lg.nz; ++k)
        for (int j = 0; j < lg.ny; ++j)
            for (int i = 0; i < lg.nx; ++i)
                radiance[lg.index(i, j, k)] = float(lightAt(i, k));
    osg::ref_ptr<LightVolume> l = new LightVolume(lg, radiance, kSun, LightModel());
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, settings(3));
    ASSERT_TRUE(r->valid()) << r->getError();
    const std::vector<double> xc = {100, 300, 500, 700}, zc = {100, 300, 500};
    const osg::Vec3d dir(0, 1, 0);
    const double S0 = 0.8 * mixturePhase(kW0, kW1, kSun * dir);
    for (double x : {0.0, 50.0, 100.0, 230.0, 410.0, 650.0, 790.0})
        for (double z : {20.0, 100.0, 180.0, 333.0, 560.0})
        {
            // Bilinear in (x, z) through the coarse centres, clamped, of ln of the light (item 5):
            // separable, so interpolate the x profile at each centre row, then in z.
            std::vector<double> rows;
            for (int k = 0; k < 3; ++k)
            {
                std::vector<double> col;
                for (int i = 0; i < 4; ++i)
                    col.push_back(std::log(double(float(lightAt(i, k)))));
                rows.push_back(interp(xc, col, x));
            }
            const double L = std::exp(interp(zc, rows, z));
            const ViewRayResult got = r->marchRay(osg::Vec3d(x, -100.0, z), dir);
            ASSERT_TRUE(got.hit);
            EXPECT_NEAR(got.radiance / got.alpha, S0 * L, 1e-5 * S0 * L) << "x " << x << " z " << z;
        }

    // The light volume of computeLight(downsample 2) on a grid that does not divide by 2 is
    // accepted: its box is the volume's.
    osg::ref_ptr<CloudVolume> odd = homogeneous(7, 5, 3, 90.0, 0.004f, 0.9f, {0.0, 50.0, 170.0, 270.0});
    LightModel m;
    m.mode = LightModel::SINGLE;
    m.downsample = 2;
    LightResult lr = computeLight(*odd, kSun, m);
    ASSERT_TRUE(lr.error.empty()) << lr.error;
    EXPECT_EQ(lr.light->getGrid().nx, 4);
    osg::ref_ptr<ReferenceRenderer> r2 = new ReferenceRenderer(*odd, *lr.light, settings(16));
    EXPECT_TRUE(r2->valid()) << r2->getError();
}

TEST(ReferenceRenderer, JitterChangesTheImageButConvergesToTheSameValue)
{
    SmallCloud c = smallCloud();
    RenderedImage plain8 = renderReference(*c.volume, *c.light, c.camera, settings(8));
    RenderedImage jit8 = renderReference(*c.volume, *c.light, c.camera, settings(8, true));
    RenderedImage plainN = renderReference(*c.volume, *c.light, c.camera, settings(4096));
    RenderedImage jitN = renderReference(*c.volume, *c.light, c.camera, settings(4096, true));
    ASSERT_TRUE(plain8.error.empty() && jit8.error.empty() && plainN.error.empty() && jitN.error.empty());
    const double peak = maxOf(plainN.radiance);
    ASSERT_GT(peak, 0.0);
    ASSERT_GT(maxOf(plainN.alpha), 0.5) << "the camera should see the cloud";
    const double coarse = maxAbsDiff(plain8.radiance, jit8.radiance);
    const double fine = maxAbsDiff(plainN.radiance, jitN.radiance);
    EXPECT_GT(coarse, 1e-2 * peak) << "jitter should move the 8-step samples";
    // The jittered error is first order in dt, the midpoint's second order: at 512 times the
    // steps their difference shrinks by far more than 50.
    EXPECT_LT(fine, coarse / 50.0);
    EXPECT_LT(fine, 1e-3 * peak);
    EXPECT_LT(maxAbsDiff(plainN.alpha, jitN.alpha), 1e-3);
    // Both converge to the same value: the 8-step images are each near the converged one.
    EXPECT_LT(maxAbsDiff(plain8.radiance, plainN.radiance), 0.2 * peak);
}

TEST(ReferenceRenderer, JitterHashIsFixedAndSpreadOverTheUnitInterval)
{
    // The values the GLSL copy must reproduce (uint arithmetic, item 3 of the header).
    // (Computed independently in Python from the definition.)
    EXPECT_EQ(viewJitterHash(0, 0, 0), 0x944fb554u);
    EXPECT_EQ(viewJitterHash(1, 0, 0), 0x1ece84a6u);
    EXPECT_EQ(viewJitterHash(0, 1, 0), 0xc67c684du);
    EXPECT_EQ(viewJitterHash(17, 42, 3), 0x0545b6abu);
    EXPECT_EQ(viewJitterOffset(1, 0, 0), double(0x1ece84a6u >> 8) / 16777216.0);
    // 64 x 64 pixels: every offset in [0, 1), spread over 16 bins, mean near 1/2.
    std::vector<int> bins(16, 0);
    double sum = 0.0;
    for (std::uint32_t y = 0; y < 64; ++y)
        for (std::uint32_t x = 0; x < 64; ++x)
        {
            const double o = viewJitterOffset(x, y, 0);
            ASSERT_GE(o, 0.0);
            ASSERT_LT(o, 1.0);
            ASSERT_EQ(float(o), o) << "exact in float";
            ++bins[int(o * 16.0)];
            sum += o;
        }
    for (int b : bins)
        EXPECT_GT(b, 256 / 2) << "a bin holds " << b << " of the expected 256";
    EXPECT_NEAR(sum / 4096.0, 0.5, 0.02);
    EXPECT_NE(viewJitterOffset(5, 5, 0), viewJitterOffset(5, 5, 1)) << "the seed changes the pattern";
}

TEST(ReferenceRenderer, ImageIndependentOfThreadCountAndEqualToItsRays)
{
    SmallCloud c = smallCloud(LightModel::CONE);
    for (bool jitter : {false, true})
    {
        RenderSettings s = settings(48, jitter, 1);
        s.ambient = 0.1;
        RenderedImage one = renderReference(*c.volume, *c.light, c.camera, s);
        ASSERT_TRUE(one.error.empty()) << one.error;
        for (int threads : {2, 3, 8, 0})
        {
            s.threads = threads;
            RenderedImage many = renderReference(*c.volume, *c.light, c.camera, s);
            ASSERT_TRUE(many.error.empty()) << many.error;
            ASSERT_EQ(many.radiance.size(), one.radiance.size());
            EXPECT_EQ(0, std::memcmp(one.radiance.data(), many.radiance.data(),
                                     one.radiance.size() * sizeof(float)));
            EXPECT_EQ(0, std::memcmp(one.alpha.data(), many.alpha.data(), one.alpha.size() * sizeof(float)));
        }
        // Each pixel is the march of its centre ray with its offset; row 0 is the top.
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*c.volume, *c.light, s);
        for (int y : {0, 7, 23})
            for (int x : {0, 13, 31})
            {
                const ViewRayResult ray =
                    r->marchRay(c.camera.eye, c.camera.rayDirection(x, y), r->pixelOffset(x, y));
                EXPECT_EQ(one.radiance[std::size_t(y) * 32 + std::size_t(x)], float(ray.radiance));
                EXPECT_EQ(one.alpha[std::size_t(y) * 32 + std::size_t(x)], float(ray.alpha));
            }
    }
}

TEST(ReferenceRenderer, RadianceIsPremultipliedAndBounded)
{
    SmallCloud c = smallCloud(LightModel::FORWARD);
    RenderSettings s = settings(64);
    s.ambient = 0.2;
    RenderedImage img = renderReference(*c.volume, *c.light, c.camera, s);
    ASSERT_TRUE(img.error.empty()) << img.error;
    // S <= max albedo * (max phase * max light + ambient) at every step, so radiance <= alpha * that.
    const double pMax = mixturePhase(0.0, 1.0, 1.0, optics::schlickKFromG(0.85));
    const double bound = 1.0 * (pMax * maxOf(c.light->getRadiance()) + s.ambient);
    for (std::size_t k = 0; k < img.radiance.size(); ++k)
    {
        ASSERT_TRUE(std::isfinite(img.radiance[k]));
        ASSERT_GE(img.radiance[k], 0.0f);
        ASSERT_GE(img.alpha[k], 0.0f);
        ASSERT_LE(img.alpha[k], 1.0f);
        EXPECT_LE(img.radiance[k], img.alpha[k] * bound * (1.0 + 1e-6) + 1e-12);
    }
}

TEST(ReferenceRenderer, EarlyExitStopsWhenOpaqueAndChangesLittle)
{
    // A dense box, optical depth 40 along x.
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 6, 4, 100.0, 0.05f, 0.95f);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), 0.6f, kSun);
    const osg::Vec3d origin(-100, 300, 200), dir(1, 0, 0);
    const double S = 0.95 * (mixturePhase(kW0, kW1, kSun.x()) * 0.6 + 0.1);
    RenderSettings s = settings(256);
    s.ambient = 0.1;
    osg::ref_ptr<ReferenceRenderer> full = new ReferenceRenderer(*v, *l, s);
    const ViewRayResult all = full->marchRay(origin, dir);
    EXPECT_EQ(all.steps, 256) << "0 never stops";
    for (double eps : {0.5, 0.1, 1e-2, 1e-4})
    {
        s.earlyExitTransmittance = eps;
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, s);
        const ViewRayResult cut = r->marchRay(origin, dir);
        EXPECT_LT(cut.steps, 256);
        EXPECT_LT(cut.transmittance, eps);
        // One step earlier it was still above the threshold.
        EXPECT_GE(cut.transmittance / std::exp(-0.05 * 800.0 / 256.0), eps * (1.0 - 1e-12));
        EXPECT_LE(all.radiance - cut.radiance, eps * S);
        EXPECT_GE(all.radiance - cut.radiance, 0.0);
        EXPECT_NEAR(cut.alpha, 1.0 - cut.transmittance, 1e-15);
    }

    // On a real cloud: every pixel within the threshold times the bound on S.
    SmallCloud c = smallCloud(LightModel::CONE);
    const double pMax = mixturePhase(0.0, 1.0, 1.0, optics::schlickKFromG(0.85));
    RenderSettings cs = settings(200);
    const RenderedImage ref = renderReference(*c.volume, *c.light, c.camera, cs);
    cs.earlyExitTransmittance = 0.05;
    const RenderedImage cut = renderReference(*c.volume, *c.light, c.camera, cs);
    const double bound = pMax * maxOf(c.light->getRadiance());
    bool anyChanged = false;
    for (std::size_t k = 0; k < ref.radiance.size(); ++k)
    {
        EXPECT_LE(ref.radiance[k] - cut.radiance[k], 0.05 * bound + 1e-6);
        EXPECT_GE(ref.radiance[k] - cut.radiance[k], -1e-6);
        anyChanged = anyChanged || cut.alpha[k] != ref.alpha[k];
    }
    EXPECT_TRUE(anyChanged) << "the cloud should be opaque somewhere";
}

TEST(ReferenceRenderer, BadInputsGiveClearErrors)
{
    osg::ref_ptr<CloudVolume> v = homogeneous(4, 4, 4, 100.0, 0.01f, 0.9f);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), 1.0f, kSun);
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();

    struct Bad
    {
        RenderSettings s;
        const char* expect;
    };
    std::vector<Bad> bad;
    for (int steps : {0, -3, 65537})
    {
        Bad b{settings(steps), "steps"};
        bad.push_back(b);
    }
    for (double e : {-0.1, 1.5, nan})
    {
        Bad b{settings(8), "earlyExitTransmittance"};
        b.s.earlyExitTransmittance = e;
        bad.push_back(b);
    }
    for (double a : {-1.0, inf, nan})
    {
        Bad b{settings(8), "ambient"};
        b.s.ambient = a;
        bad.push_back(b);
    }
    {
        Bad b{settings(8), "threads"};
        b.s.threads = -1;
        bad.push_back(b);
    }
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(200, -1000, 200);
    cam.center = osg::Vec3d(200, 200, 200);
    for (const Bad& b : bad)
    {
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, b.s);
        EXPECT_FALSE(r->valid());
        EXPECT_NE(r->getError().find(b.expect), std::string::npos) << r->getError();
        RenderedImage img = r->render(cam);
        EXPECT_EQ(img.error, r->getError());
        EXPECT_TRUE(img.radiance.empty());
        EXPECT_FALSE(r->marchRay(cam.eye, osg::Vec3d(0, 1, 0)).hit);
    }
    EXPECT_TRUE(RenderSettings().validate().empty());
    EXPECT_TRUE(settings(65536).validate().empty());

    // The camera.
    ReferenceCamera badCam = cam;
    badCam.width = 0;
    RenderedImage img = renderReference(*v, *l, badCam, settings(8));
    EXPECT_NE(img.error.find("camera"), std::string::npos) << img.error;
    badCam = cam;
    badCam.center = badCam.eye;
    img = renderReference(*v, *l, badCam, settings(8));
    EXPECT_NE(img.error.find("camera"), std::string::npos) << img.error;

    // A light volume of another box, of the wrong size, on a broken grid, without a sun.
    VolumeGrid shifted = v->getGrid();
    shifted.origin.x() += 50.0;
    osg::ref_ptr<LightVolume> other = uniformLight(shifted, 1.0f, kSun);
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *other, settings(8));
    EXPECT_NE(r->getError().find("not computed for this volume"), std::string::npos) << r->getError();
    osg::ref_ptr<LightVolume> wrongSize =
        new LightVolume(v->getGrid(), std::vector<float>(5, 1.0f), kSun, LightModel());
    r = new ReferenceRenderer(*v, *wrongSize, settings(8));
    EXPECT_NE(r->getError().find("5 radiance values for 64 light cells"), std::string::npos) << r->getError();
    VolumeGrid broken = v->getGrid();
    broken.zLevels.resize(2);
    osg::ref_ptr<LightVolume> brokenLight =
        new LightVolume(broken, std::vector<float>(64, 1.0f), kSun, LightModel());
    r = new ReferenceRenderer(*v, *brokenLight, settings(8));
    EXPECT_NE(r->getError().find("light volume: VolumeGrid"), std::string::npos) << r->getError();
    osg::ref_ptr<LightVolume> noSun = uniformLight(v->getGrid(), 1.0f, osg::Vec3d(0, 0, 0));
    r = new ReferenceRenderer(*v, *noSun, settings(8));
    EXPECT_NE(r->getError().find("sun direction"), std::string::npos) << r->getError();
    osg::ref_ptr<LightVolume> nanSun = uniformLight(v->getGrid(), 1.0f, osg::Vec3d(nan, 0, 1));
    r = new ReferenceRenderer(*v, *nanSun, settings(8));
    EXPECT_NE(r->getError().find("sun direction"), std::string::npos) << r->getError();
}

TEST(ReferenceRenderer, SingleScatteringAgreesWithThePathTracer)
{
    // The whole chain (camera, phase angle, sun normalisation, light volume, view pass) against
    // the path tracer limited to one scattering, in a homogeneous box where the trilinear view
    // pass and the tracer's constant cells are the same medium. What remains is the light grid's
    // interpolation of exp(-tau) between centres (0.2 optical depth per cell here) and noise.
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 8, 8, 100.0, 0.002f, 0.9f);
    const osg::Vec3d sun = osg::Vec3d(0.4, 0.3, 0.85) / osg::Vec3d(0.4, 0.3, 0.85).length();
    LightModel m;
    m.mode = LightModel::SINGLE;
    LightResult light = computeLight(*v, sun, m);
    ASSERT_TRUE(light.error.empty()) << light.error;
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-900, -1200, 1300);
    cam.center = osg::Vec3d(400, 400, 400);
    cam.fovyDeg = 40.0;
    cam.width = cam.height = 24;
    const RenderedImage img = renderReference(*v, *light.light, cam, settings(256));
    ASSERT_TRUE(img.error.empty()) << img.error;
    PathTracerSettings pts;
    pts.paths = 1024;
    pts.maxBounces = 1;
    const ReferenceImage pt = pathTraceImage(*v, sun, cam, pts);
    ASSERT_TRUE(pt.error.empty()) << pt.error;

    // Pixels whose whole area sees the box (the tracer averages over the pixel, the view pass
    // takes its centre).
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light.light, settings(1));
    double sumView = 0.0, sumPt = 0.0, sumSe2 = 0.0;
    int n = 0;
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x)
        {
            bool inside = true;
            for (double ox : {0.0, 1.0})
                for (double oy : {0.0, 1.0})
                    inside = inside && r->marchRay(cam.eye, cam.rayDirection(x, y, ox, oy)).hit;
            if (!inside)
                continue;
            const std::size_t k = std::size_t(y) * cam.width + x;
            sumView += img.radiance[k];
            sumPt += pt.radiance[k];
            sumSe2 += double(pt.stdError[k]) * pt.stdError[k];
            ++n;
        }
    ASSERT_GT(n, 100);
    const double ratio = sumView / sumPt, ratioSe = std::sqrt(sumSe2) / sumPt;
    EXPECT_LT(ratioSe, 0.005);
    EXPECT_NEAR(ratio, 1.0, 0.01 + 4.0 * ratioSe) << n << " pixels";
}

TEST(ReferenceRenderer, StepCellsSetTheStepsOfEachRay)
{
    // A box of 10 x 10 x 10 cells of 100 m x 50 m x 25 m. Along x a ray crosses 10 cells, so
    // n = ceil(10 / stepCells), capped at steps; a diagonal ray counts the axis it crosses cells
    // fastest. The telescoping sum makes alpha independent of n.
    VolumeGrid g = VolumeGrid::uniform(10, 10, 10, osg::Vec3d(0, 0, 0), osg::Vec3d(100.0, 50.0, 25.0));
    osg::ref_ptr<CloudVolume> v =
        makeVolume(g, std::vector<float>(g.voxelCount(), 0.002f), {1.0f}, {kW0}, {kW1});
    osg::ref_ptr<LightVolume> light = uniformLight(v->getGrid(), 0.7f, kSun);
    const osg::Vec3d eye(-50.0, 225.0, 110.0), dir(1.0, 0.0, 0.0);
    for (double cells : {0.0, 0.01, 0.3, 1.0, 2.5, 9.99, 10.0, 11.0})
    {
        RenderSettings s = settings(64);
        s.stepCells = cells;
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, s);
        ASSERT_TRUE(r->valid()) << r->getError();
        const ViewRayResult ray = r->marchRay(eye, dir);
        const int expected = cells == 0.0 ? 64 : std::max(1, std::min(64, int(std::ceil(10.0 / cells - 1.0 / 256.0))));
        EXPECT_EQ(ray.steps, expected) << "stepCells " << cells;
        EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * 1000.0), 1e-12);
    }
    // Corner to corner: 10 cells on every axis at once, 21 steps of 0.48 cells.
    osg::Vec3d diag(1000.0, 500.0, 250.0);
    const double length = diag.normalize();
    RenderSettings s = settings(1000);
    s.stepCells = 0.48;
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, s);
    const ViewRayResult ray = r->marchRay(osg::Vec3d(0, 0, 0), diag);
    EXPECT_EQ(ray.steps, 21);
    EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * length), 1e-12);
    RenderSettings bad = settings(64);
    bad.stepCells = -1.0;
    EXPECT_NE(bad.validate().find("stepCells"), std::string::npos);
    bad.stepCells = std::numeric_limits<double>::quiet_NaN();
    EXPECT_NE(bad.validate().find("stepCells"), std::string::npos);
    bad = settings(64);
    bad.skipBlock = 0;
    EXPECT_NE(bad.validate().find("skipBlock"), std::string::npos);
}

TEST(ReferenceRenderer, EmptyMacroCellsHoldNoExtinctionAnywhere)
{
    // The property skipping rests on: a point of a macro cell whose value is 0 samples sigma = 0
    // (the block dilated by one cell covers every trilinear footprint), on uniform and
    // non-uniform levels and for several block sizes, at random points and at macro-cell faces.
    osg::ref_ptr<CloudVolume> base = testscenes::smallCloudVolume();
    osg::ref_ptr<CloudVolume> nonUniform = testscenes::withGrid(
        *base, testscenes::withNonUniformLevels(base->getGrid(), 2000.0));
    Pcg32 rng(11);
    for (const CloudVolume* v : {base.get(), nonUniform.get()})
        for (int block : {1, 2, 4, 8})
        {
            const EmptySpaceGrid e = EmptySpaceGrid::build(*v, block);
            const VolumeGrid& g = v->getGrid();
            ASSERT_EQ(e.nx, (g.nx + block - 1) / block);
            ASSERT_EQ(e.zBounds.size(), std::size_t(e.nz + 1));
            const GridSampler sampler(g);
            const osg::Vec3d corner = g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.front());
            int emptyPoints = 0;
            for (int n = 0; n < 20000; ++n)
            {
                const int i = int(rng.nextFloat() * e.nx), j = int(rng.nextFloat() * e.ny),
                          k = int(rng.nextFloat() * e.nz);
                if (e.maxExtinction[e.index(i, j, k)] != 0.0f)
                    continue;
                // A point of the cell, its faces included (u = 0 or 1 on an axis, a third of the time).
                auto coord = [&](double lo, double hi)
                {
                    const float u = rng.nextFloat();
                    return u < 0.15f ? lo : u > 0.85f ? hi : lo + (hi - lo) * double(rng.nextFloat());
                };
                const osg::Vec3d local(coord(i * e.sizeX, std::min((i + 1) * e.sizeX, g.nx * g.dx)),
                                       coord(j * e.sizeY, std::min((j + 1) * e.sizeY, g.ny * g.dy)),
                                       coord(e.zBounds[k], e.zBounds[k + 1]));
                ASSERT_EQ(sampler.sample(v->getExtinction().data(), corner + local), 0.0f)
                    << "block " << block << ", macro cell " << i << " " << j << " " << k;
                ++emptyPoints;
            }
            if (block <= 4)
            {
                EXPECT_GT(e.emptyShare(), 0.05) << "block " << block << ": the test needs empty cells";
                EXPECT_GT(emptyPoints, 100);
            }
            // Not every cell is empty: the cloud is there.
            EXPECT_LT(e.emptyShare(), 1.0);
        }
}

TEST(ReferenceRenderer, SkippingEmptySpaceChangesNothingButTheWork)
{
    SmallCloud c = smallCloud(LightModel::CONE);
    osg::ref_ptr<CloudVolume> nonUniform = testscenes::withGrid(
        *c.volume, testscenes::withNonUniformLevels(c.volume->getGrid(), 2000.0));
    LightResult nl = computeLight(*nonUniform, osg::Vec3d(0.5, 0.3, 0.6), LightModel());
    ASSERT_TRUE(nl.error.empty()) << nl.error;
    for (int grid = 0; grid < 2; ++grid)
    {
        const CloudVolume& volume = grid ? *nonUniform : *c.volume;
        const LightVolume& light = grid ? *nl.light : *c.light;
        for (double stepCells : {0.0, 0.2})
            for (bool jitter : {false, true})
            {
                RenderSettings s = settings(96, jitter);
                s.ambient = 0.1;
                s.stepCells = stepCells;
                s.skipBlock = 2;
                osg::ref_ptr<ReferenceRenderer> plain = new ReferenceRenderer(volume, light, s);
                s.skipEmpty = true;
                osg::ref_ptr<ReferenceRenderer> skipping = new ReferenceRenderer(volume, light, s);
                ASSERT_TRUE(skipping->valid()) << skipping->getError();
                ASSERT_GT(skipping->getEmptySpaceGrid().emptyShare(), 0.0);
                const RenderedImage a = plain->render(c.camera), b = skipping->render(c.camera);
                ASSERT_EQ(a.radiance.size(), b.radiance.size());
                EXPECT_EQ(0, std::memcmp(a.radiance.data(), b.radiance.data(), a.radiance.size() * sizeof(float)))
                    << "grid " << grid << ", stepCells " << stepCells << ", jitter " << jitter;
                EXPECT_EQ(0, std::memcmp(a.alpha.data(), b.alpha.data(), a.alpha.size() * sizeof(float)));
                long stepsPlain = 0, stepsSkipping = 0;
                for (int y = 0; y < c.camera.height; ++y)
                    for (int x = 0; x < c.camera.width; ++x)
                    {
                        const osg::Vec3d d = c.camera.rayDirection(x, y);
                        stepsPlain += plain->marchRay(c.camera.eye, d, plain->pixelOffset(x, y)).steps;
                        stepsSkipping += skipping->marchRay(c.camera.eye, d, skipping->pixelOffset(x, y)).steps;
                    }
                EXPECT_LT(double(stepsSkipping), 0.9 * double(stepsPlain))
                    << "skipping should save samples: " << stepsSkipping << " of " << stepsPlain;
            }
    }
}

TEST(ReferenceRenderer, AnOpaqueSurfaceEndsTheRay)
{
    // A homogeneous box crossed along x: a surface at distance d ends the ray there, so the alpha
    // is that of the path inside the box up to d; a surface in front of the box hides it.
    osg::ref_ptr<CloudVolume> v = homogeneous(10, 10, 10, 100.0, 0.002f, 1.0f);
    osg::ref_ptr<LightVolume> light = uniformLight(v->getGrid(), 0.7f, kSun);
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, settings(64));
    const osg::Vec3d eye(-50.0, 450.0, 450.0), dir(1.0, 0.0, 0.0);
    for (double d : {550.0, 300.0, 50.0 + 1e-9})
    {
        const ViewRayResult ray = r->marchRay(eye, dir, 0.5, d);
        EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * (d - 50.0)), 1e-12) << d;
    }
    EXPECT_FALSE(r->marchRay(eye, dir, 0.5, 40.0).hit);
    EXPECT_EQ(r->marchRay(eye, dir, 0.5, 40.0).alpha, 0.0);
    // Per pixel through render(): a size mismatch is refused.
    ReferenceCamera cam;
    cam.eye = eye;
    cam.center = eye + dir;
    cam.width = 4;
    cam.height = 3;
    std::vector<double> wrong(5, 1.0);
    EXPECT_NE(r->render(cam, &wrong).error.find("sceneDistance"), std::string::npos);
    std::vector<double> half(12, std::numeric_limits<double>::infinity());
    for (int x = 0; x < 2; ++x)
        for (int y = 0; y < 3; ++y)
            half[std::size_t(y) * 4 + std::size_t(x)] = 20.0;
    const RenderedImage image = r->render(cam, &half);
    ASSERT_TRUE(image.error.empty()) << image.error;
    for (int y = 0; y < 3; ++y)
    {
        EXPECT_EQ(image.alpha[std::size_t(y) * 4], 0.0f);
        EXPECT_GT(image.alpha[std::size_t(y) * 4 + 3], 0.8f);
    }
}

TEST(ReferenceRenderer, TightBoundsHoldTheCloudAndShortenTheRays)
{
    // occupiedBox: every point outside it samples sigma = 0 (random points of the grid's box).
    SmallCloud c = smallCloud(LightModel::CONE);
    const VolumeGrid& g = c.volume->getGrid();
    const osg::BoundingBoxd occupied = occupiedBox(*c.volume);
    ASSERT_TRUE(occupied.valid());
    const osg::BoundingBoxd full = g.bounds();
    const osg::Vec3d corner = g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.front());
    EXPECT_GT(occupied.zMin(), 0.0) << "the cloud base is above the grid's floor";
    const GridSampler sampler(g);
    Pcg32 rng(5);
    int outside = 0;
    for (int n = 0; n < 20000; ++n)
    {
        const osg::Vec3d p(full.xMin() + (full.xMax() - full.xMin()) * double(rng.nextFloat()),
                           full.yMin() + (full.yMax() - full.yMin()) * double(rng.nextFloat()),
                           full.zMin() + (full.zMax() - full.zMin()) * double(rng.nextFloat()));
        if (occupied.contains(p - corner))
            continue;
        ++outside;
        ASSERT_EQ(sampler.sample(c.volume->getExtinction().data(), p), 0.0f) << p.x() << " " << p.y() << " " << p.z();
    }
    EXPECT_GT(outside, 1000);

    // The image: the same cloud, with fewer samples (the steps cover the occupied part only).
    RenderSettings s = settings(96);
    s.ambient = 0.1;
    s.stepCells = 0.5;
    osg::ref_ptr<ReferenceRenderer> loose = new ReferenceRenderer(*c.volume, *c.light, s);
    s.tightBounds = true;
    osg::ref_ptr<ReferenceRenderer> tight = new ReferenceRenderer(*c.volume, *c.light, s);
    const RenderedImage a = loose->render(c.camera), b = tight->render(c.camera);
    double diff = 0.0, sum = 0.0;
    long stepsLoose = 0, stepsTight = 0;
    for (int y = 0; y < c.camera.height; ++y)
        for (int x = 0; x < c.camera.width; ++x)
        {
            const std::size_t k = std::size_t(y) * std::size_t(c.camera.width) + std::size_t(x);
            diff += std::abs(double(a.radiance[k]) - double(b.radiance[k]));
            sum += double(a.radiance[k]);
            const osg::Vec3d d = c.camera.rayDirection(x, y);
            stepsLoose += loose->marchRay(c.camera.eye, d).steps;
            stepsTight += tight->marchRay(c.camera.eye, d).steps;
        }
    ASSERT_GT(sum, 0.0);
    EXPECT_LT(diff / sum, 0.02) << "tight bounds only move the sample lattice";
    EXPECT_LT(stepsTight, stepsLoose);

    // A volume with no extinction: nothing is occupied, every ray misses.
    osg::ref_ptr<CloudVolume> clear = homogeneous(4, 4, 4, 100.0, 0.0f, 1.0f);
    EXPECT_FALSE(occupiedBox(*clear).valid());
    osg::ref_ptr<LightVolume> light = uniformLight(clear->getGrid(), 0.5f, kSun);
    osg::ref_ptr<ReferenceRenderer> none = new ReferenceRenderer(*clear, *light, s);
    EXPECT_FALSE(none->marchRay(osg::Vec3d(-10.0, 200.0, 200.0), osg::Vec3d(1.0, 0.0, 0.0)).hit);
}
