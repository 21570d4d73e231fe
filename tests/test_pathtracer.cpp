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
#include "SlabIntegralEquation.h"

#include <osgClouds/CloudVolume>
#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/PathTracer>
#include <osgClouds/ReferenceRenderer>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace osgClouds;

namespace
{
const double kPi = 3.14159265358979323846;

optics::PhaseMixture isotropic()
{
    return singleLobe<optics::PhaseMixture>(optics::CLOUDS_PHASE_ISOTROPIC, 0.0);
}

optics::PhaseMixture hg(double g)
{
    return singleLobe<optics::PhaseMixture>(optics::CLOUDS_PHASE_HG, g);
}

PathTracerSettings settings(std::uint64_t paths, std::uint32_t seed = 7, int threads = 0)
{
    PathTracerSettings s;
    s.paths = paths;
    s.seed = seed;
    s.threads = threads;
    return s;
}

// The acceptance rule: within 1 % of the reference or 3 standard errors, whichever is larger
// (and never tighter than the 5e-6 rounding of a five-decimal table entry).
double tolerance(double reference, double se)
{
    return std::max(std::max(0.01 * std::fabs(reference), 3.0 * se), 5e-6);
}

struct Case
{
    const char* source;
    double albedo;
    double tau;
    double mu0;
    optics::PhaseMixture phase;
    double R;
    double T;
};

void expectMatches(const Case& c, std::uint64_t paths)
{
    SlabResult r = traceSlab(c.albedo, c.tau, c.phase, settings(paths), c.mu0);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_EQ(r.paths, paths);
    EXPECT_NEAR(r.R, c.R, tolerance(c.R, r.R_se))
        << c.source << ": R = " << r.R << " +- " << r.R_se << ", published " << c.R;
    EXPECT_NEAR(r.T, c.T, tolerance(c.T, r.T_se))
        << c.source << ": T = " << r.T << " +- " << r.T_se << ", published " << c.T;
    // The criterion must stay meaningful: the noise is far below the 1 % band.
    EXPECT_LT(r.R_se, 0.005);
    EXPECT_LT(r.T_se, 0.005);
}

/** A homogeneous cube [0, L]^3 of n^3 cells, extinction sigma (1/m), albedo a, one phase lobe. */
osg::ref_ptr<CloudVolume> cube(int n, double L, float sigma, float albedo,
                               int kind = optics::CLOUDS_PHASE_ISOTROPIC, double param = 0.0)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(n, n, n, osg::Vec3d(0, 0, 0), osg::Vec3d(L / n, L / n, L / n));
    f.extinction.assign(f.grid.voxelCount(), sigma);
    f.albedo.assign(1, albedo);
    f.lobes = PhaseLobes::single(kind, param);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** A one-pixel camera with a 0.01 degree field, looking along +x through (L/2, L/2, L/2). */
ReferenceCamera axisCamera(double L)
{
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-10.0 * L, 0.5 * L, 0.5 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.up = osg::Vec3d(0, 0, 1);
    cam.fovyDeg = 0.01;
    cam.width = 1;
    cam.height = 1;
    return cam;
}
} // namespace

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
// The trilinear medium: the field the view pass samples (GridSampler).

namespace
{
/** A 5 x 4 x 4 field over [0, 50] x [0, 40] x non-uniform levels 0, 6, 16, 19, 32 m (or uniform
 *  ones, 8 m, from z = 3 m): extinction from a fixed pattern with empty cells among dense ones
 *  (0 to about 0.2 1/m), albedo 0.5 to 0.95, and two lobes (isotropic, HG 0.7) whose weights
 *  change from cell to cell. */
osg::ref_ptr<CloudVolume> patternedField(bool uniformLevels = false)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(5, 4, 4, osg::Vec3d(0, 0, 0), osg::Vec3d(10, 10, 8));
    f.grid.zLevels = uniformLevels ? std::vector<double>{3.0, 11.0, 19.0, 27.0, 35.0}
                                   : std::vector<double>{0.0, 6.0, 16.0, 19.0, 32.0};
    const std::size_t n = f.grid.voxelCount();
    f.extinction.resize(n);
    f.albedo.resize(n);
    f.phaseWeights.resize(2 * n);
    for (std::size_t c = 0; c < n; ++c)
    {
        const unsigned h = unsigned(c) * 2654435761u;
        f.extinction[c] = (h >> 29) < 2 ? 0.0f : float((h >> 20) % 200) * 1e-3f;
        f.albedo[c] = 0.5f + 0.45f * float((h >> 8) % 100) / 99.0f;
        f.phaseWeights[2 * c] = float((h >> 12) % 10) / 9.0f;
        f.phaseWeights[2 * c + 1] = 1.0f - 0.8f * f.phaseWeights[2 * c];
    }
    f.lobes.count = 2;
    f.lobes.kind = glm::ivec4(optics::CLOUDS_PHASE_ISOTROPIC, optics::CLOUDS_PHASE_HG, 0, 0);
    f.lobes.param = glm::dvec4(0.0, 0.7, 0.0, 0.0);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** The part of the segment from a to b inside the grid's box, as parameters in [0, 1]; false
 *  when it misses. */
bool clipToGrid(const CloudVolume& v, const osg::Vec3d& a, const osg::Vec3d& b, double& t0, double& t1)
{
    const osg::BoundingBoxd box = v.getGrid().bounds();
    t0 = 0.0;
    t1 = 1.0;
    for (int k = 0; k < 3; ++k)
    {
        const double d = b[k] - a[k];
        if (d == 0.0)
        {
            if (a[k] < box._min[k] || a[k] > box._max[k])
                return false;
            continue;
        }
        double s0 = (box._min[k] - a[k]) / d, s1 = (box._max[k] - a[k]) / d;
        if (s0 > s1)
            std::swap(s0, s1);
        t0 = std::max(t0, s0);
        t1 = std::min(t1, s1);
    }
    return t1 > t0;
}

/** The integral of GridSampler's extinction from a to b by the midpoint rule, steps points over
 *  the part of the segment inside the grid's box (the medium ends there; clipping first keeps
 *  the jump at the faces out of the rule's error). */
double quadratureDepth(const CloudVolume& v, const osg::Vec3d& a, const osg::Vec3d& b, int steps)
{
    const GridSampler sampler(v.getGrid());
    double t0, t1;
    if (!clipToGrid(v, a, b, t0, t1))
        return 0.0;
    const osg::Vec3d p0 = a + (b - a) * t0, p1 = a + (b - a) * t1;
    const double h = (p1 - p0).length() / steps;
    double tau = 0.0;
    for (int i = 0; i < steps; ++i)
        tau += double(sampler.sample(v.getExtinction().data(), p0 + (p1 - p0) * ((i + 0.5) / steps))) * h;
    return tau;
}

PathTracerSettings trilinear(std::uint64_t paths, std::uint32_t seed = 7, int threads = 0)
{
    PathTracerSettings s = settings(paths, seed, threads);
    s.medium = PathTracerSettings::TRILINEAR;
    return s;
}
} // namespace

TEST(PathTracerTrilinear, OpticalDepthIsTheIntegralOfTheTrilinearField)
{
    // Oblique segments through the box, one starting inside, one along a row of cell centres, one
    // entering and leaving through the clamped margins, one crossing every level; on non-uniform
    // and on uniform levels (the tracer walks the two differently).
    const osg::Vec3d segments[][2] = {
        {osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},  {osg::Vec3d(12, 7, 9), osg::Vec3d(44, 31, 25)},
        {osg::Vec3d(-10, 15, 11), osg::Vec3d(60, 15, 11)}, {osg::Vec3d(2, 38, -3), osg::Vec3d(48, 1, 35)},
        {osg::Vec3d(25, 20, -5), osg::Vec3d(25.5, 20.2, 40)}};
    for (bool uniformLevels : {false, true})
        for (const auto& s : segments)
        {
            osg::ref_ptr<CloudVolume> field = patternedField(uniformLevels);
            const double exact = tracedOpticalDepth(*field, s[0], s[1], PathTracerSettings::TRILINEAR);
            const double fine = quadratureDepth(*field, s[0], s[1], 200000);
            EXPECT_NEAR(exact, fine, 1e-6 * fine + 1e-9)
                << "from " << s[0].x() << ", " << s[0].y() << ", " << s[0].z() << (uniformLevels ? ", uniform" : "");
            EXPECT_GT(fine, 0.1);
        }
    osg::ref_ptr<CloudVolume> v = patternedField();
    // Many segments at once: the same depths.
    const std::vector<double> batch = tracedOpticalDepths(*v, {segments[0][0], segments[1][0]},
                                                          {segments[0][1], segments[1][1]}, PathTracerSettings::TRILINEAR);
    ASSERT_EQ(batch.size(), 2u);
    EXPECT_EQ(batch[1], tracedOpticalDepth(*v, segments[1][0], segments[1][1], PathTracerSettings::TRILINEAR));
    EXPECT_TRUE(tracedOpticalDepths(*v, {segments[0][0]}, {}, PathTracerSettings::TRILINEAR).empty());
    // The piecewise-constant medium is CloudVolume::opticalDepth.
    EXPECT_EQ(tracedOpticalDepth(*v, segments[0][0], segments[0][1], PathTracerSettings::PIECEWISE_CONSTANT),
              v->opticalDepth(segments[0][0], segments[0][1]));
    // Outside the box, and degenerate segments.
    EXPECT_EQ(tracedOpticalDepth(*v, osg::Vec3d(-10, -10, -10), osg::Vec3d(-10, 60, -10), PathTracerSettings::TRILINEAR),
              0.0);
    EXPECT_EQ(tracedOpticalDepth(*v, osg::Vec3d(5, 5, 5), osg::Vec3d(5, 5, 5), PathTracerSettings::TRILINEAR), 0.0);
    osg::ref_ptr<CloudVolume> empty = new CloudVolume;
    EXPECT_EQ(tracedOpticalDepth(*empty, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1), PathTracerSettings::TRILINEAR), 0.0);
}

TEST(PathTracerTrilinear, TransmittanceOfDeltaTrackingIsExpMinusTheTrilinearDepth)
{
    const std::uint64_t n = 400000;
    const osg::Vec3d segments[][2] = {{osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},
                                      {osg::Vec3d(12, 7, 9), osg::Vec3d(30, 20, 15)},
                                      {osg::Vec3d(48, 2, 31), osg::Vec3d(3, 37, 1)}};
    for (bool uniformLevels : {false, true})
        for (const auto& s : segments)
    {
        osg::ref_ptr<CloudVolume> v = patternedField(uniformLevels);
        const double expected = std::exp(-quadratureDepth(*v, s[0], s[1], 200000));
        ASSERT_GT(expected, 0.005);
        ASSERT_LT(expected, 0.98);
        const TransmittanceEstimate t = traceTransmittance(*v, s[0], s[1], trilinear(n, 3));
        ASSERT_TRUE(t.error.empty()) << t.error;
        EXPECT_EQ(t.paths, n);
        const double se = std::sqrt(expected * (1.0 - expected) / double(n));
        EXPECT_NEAR(t.T, expected, 4.0 * se) << "from " << s[0].x() << ", " << s[0].y() << ", " << s[0].z();
    }
}

// Where the two media differ: a ray along x at y = 7.5 m lies in the first row of cells (y in
// [0, 10)), all empty, while the trilinear field there blends in the dense second row (fy = 0.25).
TEST(PathTracerTrilinear, TracesTheTrilinearFieldNotTheCells)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(4, 3, 1, osg::Vec3d(0, 0, 0), osg::Vec3d(10, 10, 10));
    f.extinction = {0, 0, 0, 0, 0.08f, 0.08f, 0.08f, 0.08f, 0, 0, 0, 0};
    f.albedo.assign(1, 0.9f);
    f.lobes = PhaseLobes::single(optics::CLOUDS_PHASE_ISOTROPIC);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(v.valid()) << report.error;
    const osg::Vec3d a(-1, 7.5, 5), b(41, 7.5, 5);
    // 0.25 * 0.08 over 40 m.
    EXPECT_NEAR(tracedOpticalDepth(*v, a, b, PathTracerSettings::TRILINEAR), 0.8, 1e-6);
    EXPECT_EQ(tracedOpticalDepth(*v, a, b, PathTracerSettings::PIECEWISE_CONSTANT), 0.0);
    const std::uint64_t n = 100000;
    const TransmittanceEstimate tri = traceTransmittance(*v, a, b, trilinear(n));
    const TransmittanceEstimate cells = traceTransmittance(*v, a, b, settings(n));
    const double expected = std::exp(-0.8);
    EXPECT_NEAR(tri.T, expected, 4.0 * std::sqrt(expected * (1.0 - expected) / double(n)));
    EXPECT_EQ(cells.T, 1.0);
}

// Single scattering of a thin ray through the patterned field, against its integral by
// quadrature of GridSampler's fields:
//   L = int sigma(s) albedo(s) p_s(theta) exp(-tau_view(s)) exp(-tau_sun(s)) ds,
// p_s the mixture of the lobes with the weights sampled at s. The piecewise-constant medium,
// traced the same way, is far from it: the test tells the media apart.
TEST(PathTracerTrilinear, SingleScatteringMatchesTheTrilinearIntegral)
{
    osg::ref_ptr<CloudVolume> v = patternedField();
    const GridSampler sampler(v->getGrid());
    const osg::Vec3d eye(-40, -12, 3), target(30, 25, 20);
    osg::Vec3d sun(0.4, -0.5, 1.0);
    sun.normalize();
    ReferenceCamera cam;
    cam.eye = eye;
    cam.center = target;
    cam.fovyDeg = 0.01;
    cam.width = cam.height = 1;
    osg::Vec3d d = target - eye;
    d.normalize();

    // The view ray inside the box, by the midpoint rule.
    double t0, t1;
    ASSERT_TRUE(clipToGrid(*v, eye, eye + d * 200.0, t0, t1));
    const osg::Vec3d p0 = eye + d * (200.0 * t0);
    const int steps = 4000;
    const double h = 200.0 * (t1 - t0) / steps;
    const double cosTheta = d * sun;
    double tauView = 0.0, expected = 0.0;
    for (int i = 0; i < steps; ++i)
    {
        const osg::Vec3d p = p0 + d * ((i + 0.5) * h);
        const double sigma = sampler.sample(v->getExtinction().data(), p);
        optics::PhaseMixture m;
        m.kind = v->getLobes().kind;
        m.param = v->getLobes().param;
        m.beta = glm::dvec4(sampler.sample(v->getPhaseWeights().data(), p, 2, 0),
                            sampler.sample(v->getPhaseWeights().data(), p, 2, 1), 0.0, 0.0);
        const double tauSun = quadratureDepth(*v, p, p + sun * 100.0, 2000);
        // The view depth to the middle of the step, then the step's own.
        const double half = 0.5 * sigma * h;
        expected += sigma * h * sampler.sample(v->getAlbedo().data(), p) * optics::phaseMixture(m, cosTheta) *
                    std::exp(-(tauView + half)) * std::exp(-tauSun);
        tauView += 2.0 * half;
    }
    ASSERT_GT(tauView, 0.5);

    PathTracerSettings s = trilinear(1000000, 21);
    s.maxBounces = 1;
    const ReferenceImage tri = pathTraceImage(*v, sun, cam, s);
    ASSERT_TRUE(tri.error.empty()) << tri.error;
    EXPECT_NEAR(tri.radiance[0], expected, 3.5 * tri.stdError[0] + 1e-4 * expected) << "se " << tri.stdError[0];
    EXPECT_LT(tri.stdError[0], 0.01 * expected);
    PathTracerSettings c = settings(1000000, 21);
    c.maxBounces = 1;
    const ReferenceImage cells = pathTraceImage(*v, sun, cam, c);
    ASSERT_TRUE(cells.error.empty()) << cells.error;
    EXPECT_GT(std::fabs(cells.radiance[0] - expected), 10.0 * cells.stdError[0])
        << "the piecewise-constant cells give " << cells.radiance[0] << ", the trilinear field " << expected;
}

// The view pass marches the same medium: its transmittance along a ray, at many fixed steps,
// is exp(-tracedOpticalDepth) of the trilinear medium (and not of the cells).
TEST(PathTracerTrilinear, TheViewPassSeesTheSameMedium)
{
    for (bool uniformLevels : {false, true})
    {
        osg::ref_ptr<CloudVolume> v = patternedField(uniformLevels);
        osg::ref_ptr<LightVolume> light = new LightVolume(
            v->getGrid(), std::vector<float>(v->getGrid().voxelCount(), 0.0f), osg::Vec3d(0, 0, 1), LightModel());
        RenderSettings settings;
        settings.steps = 20000;
        osg::ref_ptr<ReferenceRenderer> renderer = new ReferenceRenderer(*v, *light, settings);
        ASSERT_TRUE(renderer->valid()) << renderer->getError();
        const osg::Vec3d rays[][2] = {{osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},
                                      {osg::Vec3d(48, 2, 31), osg::Vec3d(3, 37, 1)},
                                      {osg::Vec3d(25, -10, 16), osg::Vec3d(26, 50, 17)}};
        for (const auto& r : rays)
        {
            osg::Vec3d d = r[1] - r[0];
            d.normalize();
            const ViewRayResult view = renderer->marchRay(r[0], d);
            ASSERT_TRUE(view.hit);
            const double traced = tracedOpticalDepth(*v, r[0], r[0] + d * 1000.0, PathTracerSettings::TRILINEAR);
            const double cells = v->opticalDepth(r[0], r[0] + d * 1000.0);
            EXPECT_NEAR(-std::log(view.transmittance), traced, 1e-4 * traced) << (uniformLevels ? "uniform" : "");
            EXPECT_GT(std::fabs(cells - traced), 0.01 * traced) << "a ray the two media see alike tells nothing";
        }
    }
}

// A homogeneous box is the same medium either way: full multiple scattering agrees within noise.
TEST(PathTracerTrilinear, HomogeneousMediumMatchesThePiecewiseConstantOne)
{
    const double L = 100.0;
    osg::ref_ptr<CloudVolume> v = cube(4, L, 0.03f, 0.97f, optics::CLOUDS_PHASE_HG, 0.6);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-2.0 * L, 0.3 * L, 0.8 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.fovyDeg = 30.0;
    cam.width = 4;
    cam.height = 3;
    const osg::Vec3d sun(0.3, 0.6, 1.0);
    const ReferenceImage tri = pathTraceImage(*v, sun, cam, trilinear(20000, 4));
    const ReferenceImage cells = pathTraceImage(*v, sun, cam, settings(20000, 5));
    ASSERT_TRUE(tri.error.empty() && cells.error.empty()) << tri.error << cells.error;
    double sumTri = 0.0, sumCells = 0.0, var = 0.0;
    for (std::size_t k = 0; k < tri.radiance.size(); ++k)
    {
        const double se = std::hypot(tri.stdError[k], cells.stdError[k]);
        EXPECT_NEAR(tri.radiance[k], cells.radiance[k], 4.0 * se + 1e-12) << k;
        sumTri += tri.radiance[k];
        sumCells += cells.radiance[k];
        var += se * se;
    }
    ASSERT_GT(sumCells, 0.0);
    EXPECT_NEAR(sumTri, sumCells, 3.0 * std::sqrt(var));
    // And the direct transmittance through it.
    const osg::Vec3d a(-5, 20, 30), b(105, 80, 70);
    const TransmittanceEstimate t = traceTransmittance(*v, a, b, trilinear(200000));
    const double expected = std::exp(-v->opticalDepth(a, b));
    EXPECT_NEAR(t.T, expected, 4.0 * std::sqrt(expected * (1.0 - expected) / 200000.0));
    EXPECT_NEAR(tracedOpticalDepth(*v, a, b, PathTracerSettings::TRILINEAR), v->opticalDepth(a, b), 1e-5);
}

TEST(PathTracerTrilinear, DeterministicAndIndependentOfThreadCount)
{
    osg::ref_ptr<CloudVolume> v = patternedField();
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-60, 20, 40);
    cam.center = osg::Vec3d(25, 20, 16);
    cam.fovyDeg = 40.0;
    cam.width = 6;
    cam.height = 5;
    const ReferenceImage a = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, trilinear(300, 5, 1));
    const ReferenceImage b = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, trilinear(300, 5, 2));
    ASSERT_TRUE(a.error.empty() && b.error.empty()) << a.error << b.error;
    double sum = 0.0;
    for (std::size_t k = 0; k < a.radiance.size(); ++k)
    {
        EXPECT_EQ(a.radiance[k], b.radiance[k]) << k;
        EXPECT_EQ(a.stdError[k], b.stdError[k]) << k;
        sum += a.radiance[k];
    }
    EXPECT_GT(sum, 0.0);
}

TEST(PathTracerTrilinear, RejectsAnUnknownMedium)
{
    osg::ref_ptr<CloudVolume> v = cube(2, 10.0, 0.1f, 0.9f);
    PathTracerSettings s = settings(10);
    s.medium = PathTracerSettings::Medium(7);
    const ReferenceImage img = pathTraceImage(*v, osg::Vec3d(0, 0, 1), axisCamera(10.0), s);
    EXPECT_NE(img.error.find("medium = 7"), std::string::npos) << img.error;
    EXPECT_NE(traceTransmittance(*v, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1), s).error.find("medium = 7"),
              std::string::npos);
}
