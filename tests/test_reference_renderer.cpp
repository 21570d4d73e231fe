// The CPU view pass (ReferenceRenderer): exactness of the step formula for constant fields, rays
// that miss, field sampling (non-uniform z levels, a coarse light grid), jitter, determinism,
// early exit and bad inputs.
// Agreement with the path tracer, the steps, skipping, opaque surfaces and tight bounds:
// test_reference_renderer_work.cpp.
#include "support/ReferenceRendererTestUtil.h"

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

// 9. For constant fields the hazed sum has a closed form for any step count n: step i's
// coverage T_i (1 - Ts) with T_i = exp(-sigma i dt), dimmed by exp(-k t_i) at its midpoint
// t_i = t0 + (i + 1/2) dt, is a geometric series; the haze weight is the rest of the coverage.
TEST(ReferenceRenderer, HazeOnConstantFieldsIsItsClosedFormForAnyStepCount)
{
    const float sigma = 0.003f, albedo = 0.9f, L = 0.7f;
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 6, 4, 100.0, sigma, albedo);
    osg::ref_ptr<LightVolume> l = uniformLight(v->getGrid(), L, kSun);
    // The box is [0, 800] m in x; the eye 20 km before it (t0 = 20 km).
    const osg::Vec3d origin(-20000.0, 310.0, 170.0), dir(1.0, 0.0, 0.0);
    const double t0 = 20000.0, length = 800.0, s = double(sigma);
    const double S = double(albedo) * mixturePhase(kW0, kW1, kSun * dir) * double(L);
    // Uniform air, and air thinning with height along this level ray at 170 m: exp(-170 / 1200) k.
    struct Air
    {
        double density, scaleHeight, k;
    };
    const Air airs[] = {{3.912 / 60000.0, 0.0, 3.912 / 60000.0},
                        {3.912 / 5000.0, 0.0, 3.912 / 5000.0},
                        {1e-2, 0.0, 1e-2},
                        {3.912 / 5000.0, 1200.0, 3.912 / 5000.0 * std::exp(-170.0 / 1200.0)}};
    for (const Air& air : airs)
        for (int steps : {1, 3, 17, 4096})
        {
            const double k = air.k;
            RenderSettings rs = settings(steps);
            rs.hazeDensity = air.density;
            rs.hazeScaleHeight = air.scaleHeight;
            osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *l, rs);
            ASSERT_TRUE(r->valid()) << r->getError();
            const ViewRayResult got = r->marchRay(origin, dir);
            const double dt = length / steps;
            const double sum = std::exp(-k * (t0 + 0.5 * dt)) * -std::expm1(-s * dt) *
                               -std::expm1(-(s + k) * length) / -std::expm1(-(s + k) * dt);
            const double alpha = -std::expm1(-s * length);
            const std::string what = "k " + std::to_string(k) + ", steps " + std::to_string(steps);
            EXPECT_NEAR(got.alpha, alpha, 1e-9 * alpha) << what; // the air hides nothing of it
            // The light is stored as a float logarithm: 1e-8 of it, relative.
            EXPECT_NEAR(got.radiance, S * sum, 1e-7 * S * sum) << what;
            EXPECT_NEAR(got.haze, alpha - sum, 1e-9 * alpha) << what;
            // The light is dimmed between the air in front of the box's near and far faces.
            EXPECT_LE(got.radiance, S * alpha * std::exp(-k * t0) * (1.0 + 1e-12)) << what;
            EXPECT_GE(got.radiance, S * alpha * std::exp(-k * (t0 + length)) * (1.0 - 1e-12)) << what;
        }
    // Without haze: no haze weight, and the radiance of the unhazed sum.
    osg::ref_ptr<ReferenceRenderer> plain = new ReferenceRenderer(*v, *l, settings(17));
    const ViewRayResult none = plain->marchRay(origin, dir);
    EXPECT_EQ(none.haze, 0.0);
    EXPECT_NEAR(none.radiance, S * -std::expm1(-s * length), 1e-7 * S);
    // Thick air: a cloud far away is all haze, with the coverage it has.
    RenderSettings thick = settings(17);
    thick.hazeDensity = 1.0;
    thick.hazeScaleHeight = 0.0;
    osg::ref_ptr<ReferenceRenderer> thickAir = new ReferenceRenderer(*v, *l, thick);
    const ViewRayResult far = thickAir->marchRay(origin, dir);
    EXPECT_EQ(far.radiance, 0.0);
    EXPECT_NEAR(far.haze, none.alpha, 1e-12);
}

// The haze's optical depth through air thinning with height: the closed form against a midpoint
// quadrature of k exp(-z / H) along the segment, level, rising, falling, short and very long
// (x up to 80: no overflow), and its float copy (the shader's arithmetic) close to it.
TEST(ReferenceRenderer, HazeDepthThroughThinningAirIsTheIntegralOfItsExtinction)
{
    const double k = 6.5e-5, H = 1200.0;
    struct Segment
    {
        double z0, z1, t;
    };
    const Segment segments[] = {{170.0, 170.0, 30000.0},  {0.0, 1.0, 400.0},       {500.0, 620.0, 5000.0},
                                {620.0, 500.0, 5000.0},   {9000.0, 0.0, 90000.0},  {0.0, 9000.0, 12000.0},
                                {-300.0, 2500.0, 4000.0}, {96000.0, 0.0, 200000.0}};
    for (const Segment& s : segments)
    {
        const int n = 200000;
        double sum = 0.0;
        for (int i = 0; i < n; ++i)
        {
            const double u = (i + 0.5) / n;
            sum += k * std::exp(-(s.z0 + (s.z1 - s.z0) * u) / H);
        }
        const double quadrature = sum * s.t / n;
        const double got = optics::cloudsHazeDepth(k, 1.0 / H, s.z0, s.z1, s.t);
        const std::string what =
            std::to_string(s.z0) + " -> " + std::to_string(s.z1) + " m over " + std::to_string(s.t) + " m";
        EXPECT_NEAR(got, quadrature, 1e-8 * quadrature) << what;
        const float gpu =
            optics_gpu::cloudsHazeDepth(float(k), float(1.0 / H), float(s.z0), float(s.z1), float(s.t));
        EXPECT_NEAR(double(gpu), got, 2e-6 * got) << what;
        EXPECT_TRUE(std::isfinite(gpu)) << what;
    }
    // Uniform air: k t.
    EXPECT_DOUBLE_EQ(optics::cloudsHazeDepth(k, 0.0, 0.0, 9000.0, 12000.0), k * 12000.0);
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
    for (double k : {-1e-5, 1.5, inf, nan})
    {
        Bad b{settings(8), "hazeDensity"};
        b.s.hazeDensity = k;
        bad.push_back(b);
    }
    for (double h : {-1.0, 2e6, inf, nan})
    {
        Bad b{settings(8), "hazeScaleHeight"};
        b.s.hazeScaleHeight = h;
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
