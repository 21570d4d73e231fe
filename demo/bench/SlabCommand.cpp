// osgclouds_bench slab: total reflection and transmission of a homogeneous slab by the Monte Carlo
// path tracer (the reference the bench measures the light models against), with the published
// value beside it where one is known for the same (albedo, tau, mu0, phase).
#include "BenchCommon.h"
#include "Commands.h"
#include "PhaseSpec.h"

#include <osgClouds/reference/PathTracer>

#include <cmath>
#include <cstdio>
#include <iostream>
#include <string>

#include <unistd.h>

namespace bench
{
namespace optics = osgClouds::optics;

namespace
{
const double kPi = 3.14159265358979323846;

// Published totals for index-matched slabs (tests/SLAB_REFERENCES.md gives the full citations).
// T includes the unscattered beam. phase: "isotropic" or "hg" with g.
struct Published
{
    double albedo;
    double tau; // INFINITY: semi-infinite, matched by tau >= kSemiInfiniteTau
    double mu0;
    const char* phase;
    double g;
    double R;
    double T;
    const char* source;
};

const double kSemiInfiniteTau = 30.0;

const Published kPublished[] = {
    {0.8, INFINITY, 1.0, "isotropic", 0.0, 0.28525, 0.0,
     "van de Hulst, Multiple Light Scattering (1980) vol. 1, semi-infinite isotropic (tau >= 30 taken as "
     "infinite)"},
    {0.99, 1.0, 0.5, "isotropic", 0.0, 0.48652, 0.49163,
     "van de Hulst, Multiple Light Scattering (1980) vol. 1 pp. 256-257"},
    {0.99, 4.0, 0.5, "hg", 0.5, 0.61996, 0.30605,
     "van de Hulst, Multiple Light Scattering (1980) vol. 2 p. 424"},
    {0.9, 2.0, 1.0, "hg", 0.75, 0.09739, 0.66096,
     "van de Hulst, Multiple Light Scattering (1980) vol. 2 p. 435 Table 35 (the MCML validation case)"},
    {0.2, 0.03125, 0.1, "isotropic", 0.0, 7.99451e-2 / kPi, (2.29844 + 7.94108e-2) / kPi,
     "DISORT test problem 1a (compare to van de Hulst vol. 1 Table 12)"},
    {1.0, 0.03125, 0.1, "isotropic", 0.0, 4.22922e-1 / kPi, (2.29844 + 4.20233e-1) / kPi,
     "DISORT test problem 1b (compare to van de Hulst vol. 1 Table 12)"},
    {0.2, 32.0, 0.1, "isotropic", 0.0, 2.59686e-1 / kPi, 0.0,
     "DISORT test problem 1d (compare to van de Hulst vol. 1 Table 12)"},
    {1.0, 32.0, 0.1, "isotropic", 0.0, 3.07390 / kPi, 6.76954e-2 / kPi,
     "DISORT test problem 1e (compare to van de Hulst vol. 1 Table 12)"},
    {1.0, 1.0, 1.0, "hg", 0.75, 2.47374e-1 / kPi, (1.15573 + 1.73849) / kPi,
     "DISORT test problem 3a (compare to van de Hulst vol. 2 Table 37)"},
    {1.0, 8.0, 1.0, "hg", 0.75, 1.59096 / kPi, (1.05389e-3 + 1.54958) / kPi,
     "DISORT test problem 3b (compare to van de Hulst vol. 2 Table 37)"},
};

const Published* findPublished(double albedo, double tau, double mu0, const PhaseSpec& phase)
{
    for (const Published& p : kPublished)
    {
        const bool samePhase = phase.phase == p.phase && (phase.phase != "hg" || phase.g == p.g);
        const bool sameTau = std::isinf(p.tau) ? tau >= kSemiInfiniteTau : tau == p.tau;
        if (samePhase && sameTau && albedo == p.albedo && mu0 == p.mu0)
            return &p;
    }
    return nullptr;
}

/** (value - reference) / se; 0 when both agree exactly, +-inf for a difference without noise. */
double diffInSe(double value, double reference, double se)
{
    const double d = value - reference;
    if (d == 0.0)
        return 0.0;
    return se > 0.0 ? d / se : std::copysign(INFINITY, d);
}
} // namespace

int runSlab(osg::ArgumentParser& args)
{
    const double albedo = readNumber(args, "--albedo", 0.9, 0.0, 1.0);
    const double tau = readNumber(args, "--tau", 1.0, 0.0, 1e4, "optical thickness");
    const double mu0 = readNumber(args, "--mu0", 1.0);
    if (!(mu0 > 0.0) || mu0 > 1.0) // half-open
        throw UsageError("--mu0 = " + Json::number(mu0) +
                         " is outside (0, 1] (cosine of the incidence angle)");
    const long long paths = readInteger(args, "--paths", 1000000, 1, 10000000000ll);
    const long long seed = readInteger(args, "--seed", 1, 0, 0xffffffffll);
    const long long threads = readInteger(args, "--threads", 0, 0, 1024);
    const long long maxBounces = readInteger(args, "--max-bounces", -1, -1, 1000000000ll);
    PhaseSpec phase = readPhaseSpec(args, "isotropic");
    const bool json = args.read("--json");
    const bool progress = args.read("--progress") || ::isatty(::fileno(stderr));
    rejectLeftovers(args);

    osgClouds::PathTracerSettings settings;
    settings.paths = std::uint64_t(paths);
    settings.seed = std::uint32_t(seed);
    settings.threads = int(threads);
    settings.maxBounces = int(maxBounces);
    int shown = -1;
    if (progress)
        settings.progress = [&shown](double f)
        {
            // One line, rewritten in place, at each tenth of a percent.
            const int permille = int(f * 1000.0);
            if (permille == shown)
                return;
            shown = permille;
            std::fprintf(stderr, "\rslab: %5.1f %%", 0.1 * permille);
            std::fflush(stderr);
        };
    osgClouds::SlabResult r = osgClouds::traceSlab(albedo, tau, phase.target, settings, mu0);
    if (progress && shown >= 0)
        std::fprintf(stderr, "\n");
    if (!r.error.empty())
        throw std::runtime_error(r.error);

    const Published* pub = findPublished(albedo, tau, mu0, phase);
    const double pathsPerSecond = r.ms > 0.0 ? double(r.paths) / (r.ms * 1e-3) : 0.0;
    if (json)
    {
        Json j;
        j.field("command", "slab")
            .field("R", r.R)
            .field("T", r.T)
            .field("R_se", r.R_se)
            .field("T_se", r.T_se);
        j.field("T_direct", r.T_direct).field("A", r.A).field("R_plus_T", r.R + r.T);
        j.field("paths", (long long)r.paths).field("ms", r.ms).field("paths_per_second", pathsPerSecond);
        j.field("albedo", albedo).field("tau", tau).field("mu0", mu0);
        j.field("phase", phase.phase).field("phase_detail", phase.text);
        std::isnan(phase.g) ? j.null("g") : j.field("g", phase.g);
        std::isnan(phase.k) ? j.null("k") : j.field("k", phase.k);
        j.field("seed", seed).field("threads", threads).field("max_bounces", maxBounces);
        j.field("T_direct_expected", std::exp(-tau / mu0));
        if (pub)
        {
            Json p;
            p.field("source", pub->source).field("R", pub->R).field("T", pub->T);
            p.field("R_diff_se", diffInSe(r.R, pub->R, r.R_se))
                .field("T_diff_se", diffInSe(r.T, pub->T, r.T_se));
            j.field("published", p);
        }
        else if (albedo == 1.0)
        {
            Json p;
            p.field("source", "exact: at albedo 1 nothing is absorbed, R + T = 1").field("R_plus_T", 1.0);
            p.field("diff_se", diffInSe(r.R + r.T, 1.0, r.R_se + r.T_se));
            j.field("published", p);
        }
        else
            j.null("published");
        j.field("cancelled", r.cancelled);
        std::cout << j.str() << std::endl;
    }
    else
    {
        std::printf("Slab by Monte Carlo path tracing (index-matched faces, T includes the direct beam)\n");
        std::printf("  albedo %g, tau %g, mu0 %g, phase %s\n", albedo, tau, mu0, phase.text.c_str());
        std::printf("  %lld paths, seed %lld, max bounces %s\n\n", (long long)r.paths, seed,
                    maxBounces < 0 ? "unlimited (Russian roulette)" : std::to_string(maxBounces).c_str());
        std::printf("  R        %.6f +- %.6f\n", r.R, r.R_se);
        std::printf("  T        %.6f +- %.6f   (direct %.6f, exp(-tau/mu0) = %.6f)\n", r.T, r.T_se,
                    r.T_direct, std::exp(-tau / mu0));
        std::printf("  A        %.6f\n", r.A);
        if (pub)
            std::printf("\n  published R %.5f (%+.2f se), T %.5f (%+.2f se)\n  source: %s\n", pub->R,
                        diffInSe(r.R, pub->R, r.R_se), pub->T, diffInSe(r.T, pub->T, r.T_se), pub->source);
        else if (albedo == 1.0)
            std::printf("\n  R + T = %.6f (exactly 1 at albedo 1: %+.2f se)\n", r.R + r.T,
                        diffInSe(r.R + r.T, 1.0, r.R_se + r.T_se));
        std::printf("\n  %.0f ms, %.3g paths/s\n", r.ms, pathsPerSecond);
    }
    return 0;
}

} // namespace bench
