// The Monte Carlo path tracer: the slab against published tables and an independent integral-
// equation solution, its limits (albedo 0 and 1, tau = 0, direct beam), determinism across thread
// counts, cancellation and bad input; the image renderer against an analytic single-scattering
// integral through a homogeneous box; the trilinear medium (the view pass's) against quadrature
// of GridSampler's field, and against the piecewise-constant medium where the two must agree.
//
// Published values (index-matched boundaries, T includes the unscattered beam); tests/SLAB_REFERENCES.md
// lists them with their sources:
//   [VH]   H. C. van de Hulst, Multiple Light Scattering, Academic Press 1980.
//          - vol. 1: semi-infinite, isotropic, a = 0.8, mu0 = 1: R = 0.28525 (also in
//            scottprahl/iadpython tests/test_combo.py, test_02_thick, and shared/data/README.md).
//          - vol. 1 pp. 256-257: isotropic, a = 0.99, b = 1, mu0 = 0.5: R = 0.48652, T = 0.49163
//            (quoted in scottprahl/iad src/ad_oblique_test.w).
//          - vol. 2 p. 424: HG g = 0.5, a = 0.99, b = 4, mu0 = 0.5: R = 0.61996, T = 0.30605
//            (scottprahl/iad src/ad_oblique_test.w).
//          - vol. 2 p. 435, Table 35: HG g = 0.75, a = 0.9, b = 2, mu0 = 1: R = 0.09739, T = 0.66096
//            (total, with exp(-2); the MCML validation case, Wang, Jacques & Zheng 1995,
//            doi:10.1016/0169-2607(95)01640-F).
//   [DI]   DISORT test problems (disotest, Stamnes et al.; as ported in eradiate/nanodisort
//          tests/test_disotest.py), fluxes for incident beam flux pi:
//          - problem 1 ("compare to VH1, Table 12"), isotropic, mu0 = 0.1: 1a b = 0.03125 a = 0.2,
//            1b b = 0.03125 a = 1, 1d b = 32 a = 0.2, 1e b = 32 a = 1.
//          - problem 3 ("compare to VH2, Table 37"), HG g = 0.75, a = 1, mu0 = 1: 3a b = 1, 3b b = 8.
//          R = flup(top) / pi, T = (rfldir + rfldn)(bottom) / pi.
// Published normal-incidence isotropic finite-slab totals beyond the semi-infinite a = 0.8 value
// were not found in a citable machine-readable source, so those pairs come from the integral
// equation (SlabIntegralEquation.h), which is first held to the published values above.
// The trilinear medium: test_pathtracer_trilinear.cpp.
#include "support/PathTracerTestUtil.h"

// ---------------------------------------------------------------------------------------------
// The independent reference, held to published values first.

TEST(SlabIntegralEquation, ReproducesPublishedValues)
{
    // [VH] vol. 1 pp. 256-257, oblique incidence.
    slabie::Result oblique = slabie::solveSlab(0.99, 1.0, 0.5, 1e-6);
    EXPECT_NEAR(oblique.R, 0.48652, 2e-5);
    EXPECT_NEAR(oblique.T, 0.49163, 2e-5);
    // [VH] semi-infinite a = 0.8 (b = 20 transmits ~1e-7).
    slabie::Result semi = slabie::solveSlab(0.8, 20.0, 1.0, 1e-6);
    EXPECT_NEAR(semi.R, 0.28525, 3e-5);
    // [DI] 1a, 1b at mu0 = 0.1. DISORT's 16-stream fluxes are themselves approximations; at this
    // grazing incidence on a thin layer they differ from the integral equation by up to 9e-4
    // (relative), so they are held to 1.5e-3 (relative), the table entries above to 2e-5.
    slabie::Result d1a = slabie::solveSlab(0.2, 0.03125, 0.1, 1e-6);
    EXPECT_NEAR(d1a.R, 7.99451e-2 / kPi, 1.5e-3 * 7.99451e-2 / kPi);
    EXPECT_NEAR(d1a.T, (2.29844 + 7.94108e-2) / kPi, 1.5e-3 * 0.757);
    slabie::Result d1b = slabie::solveSlab(1.0, 0.03125, 0.1, 1e-6);
    EXPECT_NEAR(d1b.R, 4.22922e-1 / kPi, 1.5e-3 * 4.22922e-1 / kPi);
    // Energy conservation at albedo 1 (the Galerkin system conserves it to rounding).
    slabie::Result cons = slabie::solveSlab(1.0, 2.0, 1.0, 1e-6);
    EXPECT_NEAR(cons.R + cons.T, 1.0, 1e-9);
    EXPECT_NEAR(slabie::expIntegral(1, 1.0), 0.21938393439552, 1e-12);
    EXPECT_NEAR(slabie::expIntegral(2, 2.0), 0.03753426182015, 1e-12);
}

// ---------------------------------------------------------------------------------------------
// Slab against published values.

TEST(PathTracerSlab, PublishedIsotropicVanDeHulst)
{
    const Case cases[] = {
        {"[VH] vol. 1, semi-infinite a = 0.8", 0.8, 40.0, 1.0, isotropic(), 0.28525, 0.0},
        {"[VH] vol. 1 pp. 256-257, a = 0.99 b = 1 mu0 = 0.5", 0.99, 1.0, 0.5, isotropic(), 0.48652, 0.49163},
    };
    for (const Case& c : cases)
        expectMatches(c, 200000);
}

TEST(PathTracerSlab, PublishedIsotropicDisort)
{
    const Case cases[] = {
        {"[DI] 1a", 0.2, 0.03125, 0.1, isotropic(), 7.99451e-2 / kPi, (2.29844 + 7.94108e-2) / kPi},
        {"[DI] 1b", 1.0, 0.03125, 0.1, isotropic(), 4.22922e-1 / kPi, (2.29844 + 4.20233e-1) / kPi},
        {"[DI] 1d", 0.2, 32.0, 0.1, isotropic(), 2.59686e-1 / kPi, 0.0},
        {"[DI] 1e", 1.0, 32.0, 0.1, isotropic(), 3.07390 / kPi, 6.76954e-2 / kPi},
    };
    for (const Case& c : cases)
        expectMatches(c, 200000);
}

TEST(PathTracerSlab, PublishedHenyeyGreenstein)
{
    const Case cases[] = {
        {"[VH] vol. 2 Table 35, a = 0.9 b = 2 g = 0.75", 0.9, 2.0, 1.0, hg(0.75), 0.09739, 0.66096},
        {"[VH] vol. 2 p. 424, a = 0.99 b = 4 g = 0.5 mu0 = 0.5", 0.99, 4.0, 0.5, hg(0.5), 0.61996, 0.30605},
        {"[DI] 3a", 1.0, 1.0, 1.0, hg(0.75), 2.47374e-1 / kPi, (1.15573 + 1.73849) / kPi},
        {"[DI] 3b", 1.0, 8.0, 1.0, hg(0.75), 1.59096 / kPi, (1.05389e-3 + 1.54958) / kPi},
    };
    for (const Case& c : cases)
        expectMatches(c, 200000);
}

TEST(PathTracerSlab, IntegralEquationAtNormalIncidence)
{
    // Isotropic, mu0 = 1: (albedo, tau) from thin and absorbing to thick and nearly conservative.
    const double pairs[][2] = {{0.5, 1.0}, {0.9, 1.0}, {0.8, 2.0}, {0.95, 4.0}, {0.99, 8.0}, {0.3, 0.25}};
    for (const auto& p : pairs)
    {
        const slabie::Result ref = slabie::solveSlab(p[0], p[1], 1.0, 1e-5);
        const Case c = {"integral equation", p[0], p[1], 1.0, isotropic(), ref.R, ref.T};
        SCOPED_TRACE("albedo " + std::to_string(p[0]) + ", tau " + std::to_string(p[1]));
        expectMatches(c, 200000);
    }
}

// ---------------------------------------------------------------------------------------------
// Limits.

TEST(PathTracerSlab, EnergyConservedAtAlbedoOne)
{
    for (double tau : {0.1, 1.0, 5.0})
    {
        SlabResult r = traceSlab(1.0, tau, isotropic(), settings(50000));
        ASSERT_TRUE(r.error.empty()) << r.error;
        // Nothing is absorbed and the roulette never fires at weight 1: every path ends in R or T
        // with weight 1, so R + T is 1 up to the rounding of the sums.
        const double seSum = r.R_se + r.T_se;
        EXPECT_NEAR(r.R + r.T, 1.0, std::max(3.0 * seSum, 1e-12)) << "tau " << tau;
        EXPECT_NEAR(r.A, 0.0, 1e-12);
    }
}

TEST(PathTracerSlab, DirectTransmissionIsExpMinusTau)
{
    const std::uint64_t n = 100000;
    for (double tau : {0.1, 1.0, 3.0})
    {
        SlabResult r = traceSlab(0.7, tau, hg(0.3), settings(n));
        ASSERT_TRUE(r.error.empty()) << r.error;
        const double p = std::exp(-tau);
        const double se = std::sqrt(p * (1.0 - p) / double(n)); // binomial
        EXPECT_NEAR(r.T_direct, p, 3.0 * se) << "tau " << tau;
        EXPECT_GE(r.T, r.T_direct);
    }
}

TEST(PathTracerSlab, AlbedoZeroTransmitsOnlyTheDirectBeam)
{
    const std::uint64_t n = 100000;
    for (double tau : {0.5, 2.0})
    {
        SlabResult r = traceSlab(0.0, tau, isotropic(), settings(n));
        ASSERT_TRUE(r.error.empty()) << r.error;
        EXPECT_EQ(r.R, 0.0);
        EXPECT_EQ(r.T, r.T_direct);
        const double p = std::exp(-tau);
        EXPECT_NEAR(r.T, p, 3.0 * std::sqrt(p * (1.0 - p) / double(n)));
        EXPECT_NEAR(r.T_se, std::sqrt(r.T * (1.0 - r.T) / double(n - 1)), 1e-12);
    }
}

TEST(PathTracerSlab, ZeroThicknessTransmitsEverything)
{
    for (double albedo : {0.0, 0.5, 1.0})
    {
        SlabResult r = traceSlab(albedo, 0.0, hg(0.8), settings(10000));
        ASSERT_TRUE(r.error.empty()) << r.error;
        EXPECT_EQ(r.T, 1.0);
        EXPECT_EQ(r.T_direct, 1.0);
        EXPECT_EQ(r.R, 0.0);
        EXPECT_EQ(r.T_se, 0.0);
        EXPECT_EQ(r.A, 0.0);
    }
}

TEST(PathTracerSlab, MaxBouncesLimitsTheOrders)
{
    // No scattering allowed: only the direct beam gets through, nothing is reflected.
    PathTracerSettings zero = settings(50000);
    zero.maxBounces = 0;
    SlabResult none = traceSlab(0.9, 1.0, isotropic(), zero);
    ASSERT_TRUE(none.error.empty()) << none.error;
    EXPECT_EQ(none.R, 0.0);
    EXPECT_EQ(none.T, none.T_direct);
    // More orders give more light out (same paths, same random numbers up to the cut).
    PathTracerSettings one = settings(50000);
    one.maxBounces = 1;
    PathTracerSettings all = settings(50000);
    SlabResult r1 = traceSlab(0.9, 1.0, isotropic(), one);
    SlabResult rAll = traceSlab(0.9, 1.0, isotropic(), all);
    EXPECT_GT(r1.R, 0.0);
    EXPECT_LT(r1.R, rAll.R);
    EXPECT_LT(r1.T, rAll.T);
}

TEST(PathTracerSlab, HenyeyGreensteinAcceptedAndContinuousAtZero)
{
    SlabResult iso = traceSlab(0.9, 2.0, isotropic(), settings(100000));
    SlabResult nearZero = traceSlab(0.9, 2.0, hg(1e-9), settings(100000));
    SlabResult forward = traceSlab(0.9, 2.0, hg(0.85), settings(100000));
    SlabResult backward = traceSlab(0.9, 2.0, hg(-0.5), settings(100000));
    for (const SlabResult* r : {&iso, &nearZero, &forward, &backward})
        ASSERT_TRUE(r->error.empty()) << r->error;
    EXPECT_NEAR(nearZero.R, iso.R, 3.0 * std::hypot(iso.R_se, nearZero.R_se));
    EXPECT_NEAR(nearZero.T, iso.T, 3.0 * std::hypot(iso.T_se, nearZero.T_se));
    // Forward scattering transmits more and reflects less than isotropic; backward the reverse.
    EXPECT_LT(forward.R, iso.R);
    EXPECT_GT(forward.T, iso.T);
    EXPECT_GT(backward.R, iso.R);
    // A mixture (the paper's Rayleigh + Schlick) goes through the same sampler.
    SlabResult mix =
        traceSlab(0.9, 2.0, rayleighSchlick<optics::PhaseMixture>(0.05, 0.95, 0.8), settings(20000));
    EXPECT_TRUE(mix.error.empty()) << mix.error;
    EXPECT_TRUE(std::isfinite(mix.R) && std::isfinite(mix.T));
}

// ---------------------------------------------------------------------------------------------
// Determinism, threads, progress, cancellation.

TEST(PathTracerSlab, DeterministicAndIndependentOfThreadCount)
{
    SlabResult a = traceSlab(0.95, 3.0, hg(0.6), settings(60000, 42, 1));
    SlabResult b = traceSlab(0.95, 3.0, hg(0.6), settings(60000, 42, 2));
    SlabResult c = traceSlab(0.95, 3.0, hg(0.6), settings(60000, 42, 5));
    SlabResult again = traceSlab(0.95, 3.0, hg(0.6), settings(60000, 42, 1));
    // Bit-identical, not merely close.
    for (const SlabResult* r : {&b, &c, &again})
    {
        EXPECT_EQ(r->R, a.R);
        EXPECT_EQ(r->T, a.T);
        EXPECT_EQ(r->R_se, a.R_se);
        EXPECT_EQ(r->T_se, a.T_se);
        EXPECT_EQ(r->T_direct, a.T_direct);
    }
    SlabResult other = traceSlab(0.95, 3.0, hg(0.6), settings(60000, 43, 2));
    EXPECT_NE(other.R, a.R);
}

TEST(PathTracerSlab, ProgressIsMonotoneAndEndsAtOne)
{
    PathTracerSettings s = settings(100000, 1, 2);
    std::vector<double> seen;
    s.progress = [&](double f) { seen.push_back(f); };
    SlabResult r = traceSlab(0.9, 1.0, isotropic(), s);
    ASSERT_TRUE(r.error.empty()) << r.error;
    ASSERT_FALSE(seen.empty());
    for (std::size_t i = 1; i < seen.size(); ++i)
        EXPECT_GE(seen[i], seen[i - 1]);
    EXPECT_EQ(seen.back(), 1.0);
}

TEST(PathTracerSlab, CancelStopsEarly)
{
    // 1e10 paths would take about an hour; another thread cancels after 100 ms.
    std::atomic<bool> cancel(false);
    PathTracerSettings s = settings(10000000000ull, 1, 2);
    s.cancel = &cancel;
    std::thread canceller(
        [&]
        {
            std::this_thread::sleep_for(std::chrono::milliseconds(100));
            cancel = true;
        });
    SlabResult r = traceSlab(0.99, 10.0, isotropic(), s);
    canceller.join();
    EXPECT_TRUE(r.error.empty()) << r.error;
    EXPECT_TRUE(r.cancelled);
    EXPECT_GT(r.paths, 0u);
    EXPECT_LT(r.paths, s.paths / 1000);
    EXPECT_LT(r.ms, 5000.0);
    EXPECT_TRUE(std::isfinite(r.R) && std::isfinite(r.T));

    // Cancelled before it starts: no paths, no numbers, no crash.
    std::atomic<bool> already(true);
    PathTracerSettings s2 = settings(100000);
    s2.cancel = &already;
    SlabResult r2 = traceSlab(0.9, 1.0, isotropic(), s2);
    EXPECT_TRUE(r2.cancelled);
    EXPECT_EQ(r2.paths, 0u);
    EXPECT_TRUE(std::isnan(r2.R));
}

TEST(PathTracerSlab, ThrowingProgressCallbackIsAnErrorNotACrash)
{
    PathTracerSettings s = settings(100000, 1, 2);
    s.progress = [](double) { throw std::runtime_error("progress failed"); };
    SlabResult r = traceSlab(0.9, 1.0, isotropic(), s);
    EXPECT_NE(r.error.find("progress failed"), std::string::npos) << r.error;
}

// ---------------------------------------------------------------------------------------------
// Bad input.

TEST(PathTracerSlab, RejectsBadInputs)
{
    const double nan = std::numeric_limits<double>::quiet_NaN();
    const double inf = std::numeric_limits<double>::infinity();
    struct Bad
    {
        double albedo, tau, mu0;
        PathTracerSettings s;
        optics::PhaseMixture phase;
        const char* expect;
    };
    PathTracerSettings zeroPaths = settings(0);
    PathTracerSettings tooMany = settings(20000000000ull);
    PathTracerSettings badBounces = settings(10);
    badBounces.maxBounces = -2;
    PathTracerSettings badThreads = settings(10);
    badThreads.threads = -1;
    optics::PhaseMixture negativeWeight = isotropic();
    negativeWeight.beta[0] = -1.0;
    optics::PhaseMixture badG = hg(1.5);
    optics::PhaseMixture badKind = isotropic();
    badKind.kind[0] = 9;
    optics::PhaseMixture nanWeight = isotropic();
    nanWeight.beta[1] = nan;
    const Bad bad[] = {
        {-0.1, 1.0, 1.0, settings(10), isotropic(), "albedo = -0.1 is outside [0, 1]"},
        {1.1, 1.0, 1.0, settings(10), isotropic(), "albedo = 1.1 is outside [0, 1]"},
        {nan, 1.0, 1.0, settings(10), isotropic(), "albedo = nan"},
        {0.5, -1.0, 1.0, settings(10), isotropic(), "tau = -1 is outside [0, 10000]"},
        {0.5, inf, 1.0, settings(10), isotropic(), "tau = inf"},
        {0.5, 2e4, 1.0, settings(10), isotropic(), "tau = 20000 is outside"},
        {0.5, 1.0, 0.0, settings(10), isotropic(), "mu0 = 0 is outside (0, 1]"},
        {0.5, 1.0, 1.5, settings(10), isotropic(), "mu0 = 1.5"},
        {0.5, 1.0, 1.0, zeroPaths, isotropic(), "paths = 0 is outside [1, 10000000000]"},
        {0.5, 1.0, 1.0, tooMany, isotropic(), "paths = 20000000000 is outside"},
        {0.5, 1.0, 1.0, badBounces, isotropic(), "maxBounces = -2"},
        {0.5, 1.0, 1.0, badThreads, isotropic(), "threads = -1 is negative"},
        {0.5, 1.0, 1.0, settings(10), negativeWeight, "phase lobe 0: weight -1"},
        {0.5, 1.0, 1.0, settings(10), badG, "phase lobe 0: parameter 1.5 is outside [-1, 1]"},
        {0.5, 1.0, 1.0, settings(10), badKind, "phase lobe 0: unknown kind 9"},
        {0.5, 1.0, 1.0, settings(10), nanWeight, "phase lobe 1: weight nan"},
    };
    for (const Bad& b : bad)
    {
        SlabResult r = traceSlab(b.albedo, b.tau, b.phase, b.s, b.mu0);
        EXPECT_NE(r.error.find(b.expect), std::string::npos)
            << "error '" << r.error << "', expected '" << b.expect << "'";
        EXPECT_EQ(r.error.rfind("traceSlab: ", 0), 0u) << r.error;
        EXPECT_EQ(r.paths, 0u);
        EXPECT_TRUE(std::isnan(r.R));
    }
}

// ---------------------------------------------------------------------------------------------
// Camera and images.

TEST(ReferenceCamera, RaysAndValidation)
{
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(0, -10, 0);
    cam.center = osg::Vec3d(0, 0, 0);
    cam.up = osg::Vec3d(0, 0, 1);
    cam.width = 4;
    cam.height = 2;
    cam.fovyDeg = 90.0;
    EXPECT_EQ(cam.validate(), "");
    // The image centre is the corner shared by the four middle pixels.
    osg::Vec3d centre = cam.rayDirection(2, 1, 0.0, 0.0);
    EXPECT_NEAR(centre.y(), 1.0, 1e-12);
    // Top edge at 45 degrees up (fovy 90), right edge at atan(2) (aspect 2).
    osg::Vec3d top = cam.rayDirection(2, 0, 0.0, 0.0);
    EXPECT_NEAR(top.z(), std::sqrt(0.5), 1e-12);
    osg::Vec3d right = cam.rayDirection(3, 1, 1.0, 0.0);
    EXPECT_NEAR(right.x() / right.y(), 2.0, 1e-12);
    osg::Vec3d left = cam.rayDirection(0, 1, 0.5, 0.5);
    EXPECT_LT(left.x(), 0.0);
    EXPECT_NEAR(left.length(), 1.0, 1e-12);

    ReferenceCamera bad = cam;
    bad.center = bad.eye;
    EXPECT_NE(bad.validate().find("coincide"), std::string::npos);
    bad = cam;
    bad.up = osg::Vec3d(0, 1, 0);
    EXPECT_NE(bad.validate().find("parallel"), std::string::npos);
    bad = cam;
    bad.fovyDeg = 180.0;
    EXPECT_NE(bad.validate().find("fovyDeg"), std::string::npos);
    bad = cam;
    bad.width = 0;
    EXPECT_NE(bad.validate().find("size"), std::string::npos);
    bad = cam;
    bad.eye.x() = std::numeric_limits<double>::quiet_NaN();
    EXPECT_NE(bad.validate().find("finite"), std::string::npos);
}

TEST(PathTraceImage, FiniteNonNegativeAndZeroWhereRaysMiss)
{
    const double L = 100.0;
    osg::ref_ptr<CloudVolume> v = cube(4, L, 0.02f, 0.9f, optics::CLOUDS_PHASE_HG, 0.7);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(0.5 * L - 3.0 * L, 0.5 * L, 0.5 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.fovyDeg = 60.0;
    cam.width = 12;
    cam.height = 12;
    ReferenceImage img = pathTraceImage(*v, osg::Vec3d(0.3, -0.2, 1.0), cam, settings(200, 3));
    ASSERT_TRUE(img.error.empty()) << img.error;
    ASSERT_EQ(img.radiance.size(), 144u);
    ASSERT_EQ(img.stdError.size(), 144u);
    EXPECT_FALSE(img.cancelled);
    for (std::size_t k = 0; k < img.radiance.size(); ++k)
    {
        EXPECT_TRUE(std::isfinite(img.radiance[k])) << k;
        EXPECT_GE(img.radiance[k], 0.0f) << k;
        EXPECT_TRUE(std::isfinite(img.stdError[k])) << k;
        EXPECT_GE(img.stdError[k], 0.0f) << k;
    }
    // The cube covers the middle of the frame; the corner rays pass beside it.
    for (int k : {0, 11, 132, 143})
    {
        EXPECT_EQ(img.radiance[std::size_t(k)], 0.0f) << k;
        EXPECT_EQ(img.stdError[std::size_t(k)], 0.0f) << k;
    }
    EXPECT_GT(img.radiance[5 * 12 + 5], 0.0f);
    EXPECT_GT(img.radiance[6 * 12 + 6], 0.0f);
}

// Single scattering through a homogeneous box: a thin ray along +x at y = z = L/2, sun along +z.
// Every point of the ray is L/2 below the top face, so
//     L_ss = int_0^L sigma a p(0) exp(-sigma s) exp(-sigma L/2) ds = a p(0) exp(-sigma L/2) (1 - exp(-sigma
//     L)).
TEST(PathTraceImage, SingleScatteringMatchesAnalyticPerpendicularSun)
{
    const double L = 1000.0;
    const double sigma = 1e-4; // optical thickness 0.1 along the ray
    const double a = 0.8;
    osg::ref_ptr<CloudVolume> v = cube(5, L, float(sigma), float(a));
    PathTracerSettings s = settings(1000000, 11);
    s.maxBounces = 1;
    ReferenceImage img = pathTraceImage(*v, osg::Vec3d(0, 0, 1), axisCamera(L), s);
    ASSERT_TRUE(img.error.empty()) << img.error;
    const double expected = a / (4.0 * kPi) * std::exp(-sigma * L / 2.0) * (1.0 - std::exp(-sigma * L));
    EXPECT_NEAR(img.radiance[0], expected, 3.0 * img.stdError[0]) << "se " << img.stdError[0];
    EXPECT_LT(img.stdError[0], 0.01 * expected);
}

// The sun at 45 degrees in the x-z plane, l = (1, 0, 1)/sqrt(2), HG g = 0.5: the shadow ray from
// (s, L/2, L/2) leaves through the top while s < L/2 (length L/sqrt(2)) and through x = L after
// (length sqrt(2) (L - s)); cos theta = d . l = 1/sqrt(2) (forward scattering). With r = sqrt(2):
//     L_ss = a sigma p [ exp(-sigma r L/2) (1 - exp(-sigma L/2)) / sigma
//                      + exp(-sigma r L) (exp(sigma (r-1) L) - exp(sigma (r-1) L/2)) / (sigma (r-1)) ].
TEST(PathTraceImage, SingleScatteringMatchesAnalyticObliqueSunHG)
{
    const double L = 1000.0;
    const double sigma = 1e-4;
    const double a = 0.9;
    const double g = 0.5;
    osg::ref_ptr<CloudVolume> v = cube(5, L, float(sigma), float(a), optics::CLOUDS_PHASE_HG, g);
    PathTracerSettings s = settings(1000000, 12);
    s.maxBounces = 1;
    ReferenceImage img = pathTraceImage(*v, osg::Vec3d(1, 0, 1), axisCamera(L), s);
    ASSERT_TRUE(img.error.empty()) << img.error;
    const double r = std::sqrt(2.0);
    const double p = optics::phaseHG(g, 1.0 / r);
    const double expected =
        a * sigma * p *
        (std::exp(-sigma * r * L / 2.0) * (1.0 - std::exp(-sigma * L / 2.0)) / sigma +
         std::exp(-sigma * r * L) *
             (std::exp(sigma * (r - 1.0) * L) - std::exp(sigma * (r - 1.0) * L / 2.0)) / (sigma * (r - 1.0)));
    EXPECT_NEAR(img.radiance[0], expected, 3.0 * img.stdError[0]) << "se " << img.stdError[0];
    EXPECT_LT(img.stdError[0], 0.01 * expected);
    // Multiple scattering only adds light.
    PathTracerSettings all = settings(200000, 12);
    ReferenceImage full = pathTraceImage(*v, osg::Vec3d(1, 0, 1), axisCamera(L), all);
    EXPECT_GT(full.radiance[0], img.radiance[0] - 3.0f * (img.stdError[0] + full.stdError[0]));
}

TEST(PathTraceImage, DeterministicAndIndependentOfThreadCount)
{
    const double L = 50.0;
    osg::ref_ptr<CloudVolume> v = cube(3, L, 0.05f, 0.95f, optics::CLOUDS_PHASE_HG, 0.8);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-2.0 * L, 0.3 * L, 0.6 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.width = 6;
    cam.height = 5;
    cam.fovyDeg = 40.0;
    ReferenceImage a = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, settings(300, 5, 1));
    ReferenceImage b = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, settings(300, 5, 2));
    ASSERT_TRUE(a.error.empty() && b.error.empty()) << a.error << b.error;
    for (std::size_t k = 0; k < a.radiance.size(); ++k)
    {
        EXPECT_EQ(a.radiance[k], b.radiance[k]) << k;
        EXPECT_EQ(a.stdError[k], b.stdError[k]) << k;
    }
}

TEST(PathTraceImage, CancelAndBadInputs)
{
    osg::ref_ptr<CloudVolume> v = cube(2, 10.0, 0.1f, 0.9f);
    ReferenceCamera cam = axisCamera(10.0);
    std::atomic<bool> already(true);
    PathTracerSettings s = settings(1000);
    s.cancel = &already;
    ReferenceImage c = pathTraceImage(*v, osg::Vec3d(0, 0, 1), cam, s);
    EXPECT_TRUE(c.error.empty()) << c.error;
    EXPECT_TRUE(c.cancelled);
    ASSERT_EQ(c.radiance.size(), 1u);
    EXPECT_TRUE(std::isnan(c.radiance[0]));

    ReferenceCamera badCam = cam;
    badCam.center = badCam.eye;
    EXPECT_NE(
        pathTraceImage(*v, osg::Vec3d(0, 0, 1), badCam, settings(10)).error.find("pathTraceImage: camera"),
        std::string::npos);
    EXPECT_NE(pathTraceImage(*v, osg::Vec3d(0, 0, 0), cam, settings(10)).error.find("sunDirection"),
              std::string::npos);
    EXPECT_NE(
        pathTraceImage(*v, osg::Vec3d(0, std::nan(""), 1), cam, settings(10)).error.find("sunDirection"),
        std::string::npos);
    EXPECT_NE(pathTraceImage(*v, osg::Vec3d(0, 0, 1), cam, settings(0)).error.find("paths = 0"),
              std::string::npos);
    osg::ref_ptr<CloudVolume> empty = new CloudVolume;
    ReferenceImage e = pathTraceImage(*empty, osg::Vec3d(0, 0, 1), cam, settings(10));
    EXPECT_NE(e.error.find("pathTraceImage: volume"), std::string::npos) << e.error;
    EXPECT_TRUE(e.radiance.empty());
}

// ---------------------------------------------------------------------------------------------
