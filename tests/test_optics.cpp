// Property tests of the phase functions and samplers: normalisation, CDFs, sampled
// distributions (chi-square and Kolmogorov-Smirnov), recovered asymmetry, unbiased estimators,
// and the float copy (what the shader computes) against the double reference.
#include "OpticsTestUtil.h"

#include <osgClouds/reference/Numerics>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <cmath>

using namespace testutil;
namespace gpu = osgClouds::optics_gpu;

namespace
{
// Fixed seeds make every statistical test deterministic; the thresholds below are what a
// correct sampler passes with probability 1 - 1e-3 for a fresh seed, so a wrong one fails.
const double kMinPValue = 1e-3;

const std::vector<double> kAsymmetries = {-0.99, -0.9, -0.5, -0.1, 0.0, 0.1, 0.5, 0.87, 0.9, 0.99};

std::vector<optics::PhaseMixture> allTargets()
{
    std::vector<optics::PhaseMixture> t;
    t.push_back(lobe(optics::CLOUDS_PHASE_ISOTROPIC, 0.0));
    t.push_back(lobe(optics::CLOUDS_PHASE_RAYLEIGH, 0.0));
    for (double a : kAsymmetries)
    {
        t.push_back(lobe(optics::CLOUDS_PHASE_SCHLICK, a));
        t.push_back(lobe(optics::CLOUDS_PHASE_HG, a));
        t.push_back(osgClouds::rayleighSchlick<optics::PhaseMixture>(0.3, 0.7, a));
    }
    optics::PhaseMixture four;
    four.kind = glm::ivec4(optics::CLOUDS_PHASE_RAYLEIGH, optics::CLOUDS_PHASE_SCHLICK,
                           optics::CLOUDS_PHASE_HG, optics::CLOUDS_PHASE_ISOTROPIC);
    four.param = glm::dvec4(0.0, 0.95, -0.4, 0.0);
    four.beta = glm::dvec4(0.1, 0.5, 0.3, 0.1);
    t.push_back(four);
    return t;
}

std::string describe(const optics::PhaseMixture& m)
{
    std::string s;
    for (int i = 0; i < 4; ++i)
        if (m.beta[i] > 0.0)
            s += std::string(osgClouds::phaseKindName(m.kind[i])) + "(" + std::to_string(m.param[i]) + ")*" +
                 std::to_string(m.beta[i]) + " ";
    return s;
}
} // namespace

TEST(PhaseProperty, EveryPhaseFunctionIntegratesToOne)
{
    // The issue asks for 1e-4 at |g| <= 0.99; the graded quadrature holds 1e-9.
    for (const optics::PhaseMixture& m : allTargets())
    {
        double integral =
            osgClouds::integrateOverSphere([&](double c) { return optics::phaseMixture(m, c); });
        EXPECT_NEAR(integral, 1.0, 1e-9) << describe(m);
    }
}

TEST(PhaseProperty, FloatCopyIntegratesToOne)
{
    // The float arithmetic the shader performs keeps the normalisation to float precision.
    for (double a : kAsymmetries)
    {
        float af = float(a);
        double s =
            osgClouds::integrateOverSphere([&](double c) { return double(gpu::phaseSchlick(af, float(c))); });
        double h =
            osgClouds::integrateOverSphere([&](double c) { return double(gpu::phaseHG(af, float(c))); });
        EXPECT_NEAR(s, 1.0, 1e-4) << "schlick " << a;
        EXPECT_NEAR(h, 1.0, 1e-4) << "hg " << a;
    }
}

TEST(PhaseProperty, CdfIsTheIntegralOfTheDensity)
{
    for (const optics::PhaseMixture& m : allTargets())
        for (double c : {-0.999, -0.5, 0.0, 0.3, 0.9, 0.999})
        {
            double numeric = 2.0 * M_PI *
                             osgClouds::integrateOverCos(
                                 [&](double t) { return t <= c ? optics::phaseMixture(m, t) : 0.0; });
            // The step at c costs the graded quadrature some accuracy: integrate the two pieces
            // separately by mapping [-1, c] onto [-1, 1].
            double half = 0.5 * (c + 1.0);
            double exact = 2.0 * M_PI * half *
                           osgClouds::integrateOverCos(
                               [&](double t) { return optics::phaseMixture(m, -1.0 + half * (t + 1.0)); });
            EXPECT_NEAR(optics::cdfMixture(m, c), exact, 1e-9) << describe(m) << " at " << c;
            EXPECT_NEAR(numeric, exact, 1e-2); // sanity of the mapped quadrature itself
        }
}

TEST(PhaseProperty, KnownValues)
{
    // Closed forms at chosen points (not the implementation's formulas).
    EXPECT_NEAR(optics::phaseRayleigh(0.0), 3.0 / (16.0 * M_PI), 1e-16);
    EXPECT_NEAR(optics::phaseSchlick(0.5, 0.0), 0.75 / (4.0 * M_PI), 1e-16);
    EXPECT_NEAR(optics::phaseHG(0.5, 0.0), 0.75 / (4.0 * M_PI * std::pow(1.25, 1.5)), 1e-16);
    EXPECT_NEAR(optics::schlickKFromG(0.87), 1.55 * 0.87 - 0.55 * 0.87 * 0.87 * 0.87, 1e-15);
    // Eq. 6 at k = 0.87, u = 0.5: cos = (1 + 0.87 - 1) / (0.87 - 0.87 + 1) = 0.87.
    EXPECT_NEAR(optics::cloudsCosFrom(optics::cloudsInvCdfSchlick(0.87, 0.5)), 0.87, 1e-15);
    // Rayleigh median is cos = 0 by symmetry; u = 0.25 solves c^3 + 3c + 2 = 0.
    EXPECT_NEAR(optics::cloudsCosFrom(optics::cloudsInvCdfRayleigh(0.5)), 0.0, 1e-15);
    double c = optics::cloudsCosFrom(optics::cloudsInvCdfRayleigh(0.25));
    EXPECT_NEAR(c * c * c + 3.0 * c + 2.0, 0.0, 1e-14);
}

TEST(SamplerProperty, InverseCdfInvertsCdf)
{
    for (double a : kAsymmetries)
        for (int i = 0; i <= 1000; ++i)
        {
            double u = i / 1000.0 * (1.0 - 1e-12);
            EXPECT_NEAR(optics::cdfSchlick(a, optics::cloudsCosFrom(optics::cloudsInvCdfSchlick(a, u))), u,
                        1e-12);
            EXPECT_NEAR(optics::cdfHG(a, optics::cloudsCosFrom(optics::cloudsInvCdfHG(a, u))), u, 1e-11);
            EXPECT_NEAR(optics::cdfRayleigh(optics::cloudsCosFrom(optics::cloudsInvCdfRayleigh(u))), u,
                        1e-13);
        }
}

TEST(SamplerProperty, HistogramsMatchTheAnalyticCdf)
{
    // For every sampler and target: 40 equal-probability bins of the sampler's own CDF,
    // Pearson chi-square p > 1e-3 and Kolmogorov-Smirnov p > 1e-3, 20,000 samples each.
    const int n = 20000, bins = 40;
    const glm::dvec3 axis = glm::normalize(glm::dvec3(0.3, -0.2, 0.9));
    struct Case
    {
        int sampler;
        double param;
        optics::PhaseMixture target;
    };
    std::vector<Case> cases;
    for (double a : {-0.9, 0.0, 0.5, 0.87, 0.99})
    {
        cases.push_back({optics::CLOUDS_SAMPLER_SCHLICK, a, lobe(optics::CLOUDS_PHASE_SCHLICK, a)});
        cases.push_back({optics::CLOUDS_SAMPLER_HG, a, lobe(optics::CLOUDS_PHASE_HG, a)});
        cases.push_back({optics::CLOUDS_SAMPLER_MIXTURE, 0.0,
                         osgClouds::rayleighSchlick<optics::PhaseMixture>(0.4, 0.6, a)});
    }
    cases.push_back({optics::CLOUDS_SAMPLER_RAYLEIGH, 0.0, lobe(optics::CLOUDS_PHASE_RAYLEIGH, 0.0)});
    cases.push_back({optics::CLOUDS_SAMPLER_UNIFORM_SPHERE, 0.0, lobe(optics::CLOUDS_PHASE_HG, 0.5)});
    cases.push_back({optics::CLOUDS_SAMPLER_UNIFORM_CONE, 0.6, lobe(optics::CLOUDS_PHASE_HG, 0.5)});
    cases.push_back({optics::CLOUDS_SAMPLER_MIXTURE, 0.0, allTargets().back()});

    osgClouds::Pcg32 rng(2024);
    for (const Case& cs : cases)
    {
        SCOPED_TRACE(std::string(osgClouds::samplerName(cs.sampler)) + " " + std::to_string(cs.param) + " " +
                     describe(cs.target));
        auto cdf = [&](double c) { return optics::samplerCdf(cs.sampler, cs.param, cs.target, c); };
        std::vector<double> cosines;
        std::vector<std::size_t> counts(bins, 0);
        for (int i = 0; i < n; ++i)
        {
            optics::PhaseSample s = optics::samplePhase(cs.sampler, cs.param, cs.target, axis,
                                                        glm::dvec2(rng.nextDouble(), rng.nextDouble()));
            cosines.push_back(s.cos_theta);
            counts[std::min(bins - 1, int(cdf(s.cos_theta) * bins))]++;
        }
        osgClouds::ChiSquareResult chi =
            osgClouds::chiSquareTest(counts, std::vector<double>(bins, 1.0 / bins));
        EXPECT_GT(chi.pValue, kMinPValue) << "chi2 " << chi.chi2 << " on " << chi.dof;
        osgClouds::KsResult ks = osgClouds::ksTest(cosines, cdf);
        EXPECT_GT(ks.pValue, kMinPValue) << "KS D " << ks.d;
    }
}

TEST(SamplerProperty, WrongCdfIsDetected)
{
    // The same statistics reject a sampler whose distribution is off by a little: HG(0.5)
    // samples tested against HG(0.45). This proves the thresholds above have power.
    const int n = 20000;
    osgClouds::Pcg32 rng(99);
    std::vector<double> cosines;
    for (int i = 0; i < n; ++i)
        cosines.push_back(optics::cloudsCosFrom(optics::cloudsInvCdfHG(0.5, rng.nextDouble())));
    EXPECT_LT(osgClouds::ksTest(cosines, [](double c) { return optics::cdfHG(0.45, c); }).pValue, kMinPValue);
}

TEST(SamplerProperty, MeanCosineOfHGSamplesRecoversG)
{
    const int n = 400000;
    osgClouds::Pcg32 rng(5);
    for (double g : {-0.9, -0.5, 0.0, 0.3, 0.7, 0.87, 0.99})
    {
        double sum = 0.0, sum2 = 0.0;
        for (int i = 0; i < n; ++i)
        {
            double c =
                optics::samplePhase(optics::CLOUDS_SAMPLER_HG, g, lobe(optics::CLOUDS_PHASE_HG, g),
                                    glm::dvec3(0, 0, 1), glm::dvec2(rng.nextDouble(), rng.nextDouble()))
                    .cos_theta;
            sum += c;
            sum2 += c * c;
        }
        double mean = sum / n, sd = std::sqrt(std::max(0.0, sum2 / n - mean * mean));
        EXPECT_NEAR(mean, g, 5.0 * sd / std::sqrt(double(n)) + 1e-12) << "g " << g;
    }
}

TEST(SamplerProperty, SampledDirectionsAreUniformInAzimuth)
{
    // The azimuth around the axis is uniform: the mean direction lies on the axis.
    const glm::dvec3 axis = glm::normalize(glm::dvec3(-1, 4, 2));
    const int n = 200000;
    osgClouds::Pcg32 rng(11);
    glm::dvec3 sum(0.0);
    double cosSum = 0.0;
    for (int i = 0; i < n; ++i)
    {
        optics::PhaseSample s = optics::samplePhase(optics::CLOUDS_SAMPLER_UNIFORM_CONE, 0.2, lobe(0, 0),
                                                    axis, glm::dvec2(rng.nextDouble(), rng.nextDouble()));
        sum += s.dir;
        cosSum += s.cos_theta;
    }
    glm::dvec3 perpendicular = sum - axis * glm::dot(sum, axis);
    EXPECT_LT(glm::length(perpendicular) / n, 5e-3);
    EXPECT_NEAR(cosSum / n, 0.6, 3e-3); // the mean of cos uniform on [0.2, 1]
}

TEST(SamplerProperty, ImportanceEstimatorsAreUnbiased)
{
    // (1/N) sum value/pdf estimates the integral of the target over the sphere, 1, for every
    // sampler that covers the sphere; the exact mixture sampler does it with zero variance.
    const int n = 200000;
    const glm::dvec3 axis(0, 0, 1);
    optics::PhaseMixture target = osgClouds::rayleighSchlick<optics::PhaseMixture>(0.05, 0.95, 0.8);
    struct Case
    {
        int sampler;
        double param;
    };
    osgClouds::Pcg32 rng(17);
    double varUniform = 0.0, varSchlick = 0.0;
    for (Case cs :
         {Case{optics::CLOUDS_SAMPLER_UNIFORM_SPHERE, 0.0}, Case{optics::CLOUDS_SAMPLER_SCHLICK, 0.8},
          Case{optics::CLOUDS_SAMPLER_SCHLICK, 0.5}, Case{optics::CLOUDS_SAMPLER_MIXTURE, 0.0},
          Case{optics::CLOUDS_SAMPLER_HG, 0.7}, Case{optics::CLOUDS_SAMPLER_RAYLEIGH, 0.0}})
    {
        double sum = 0.0, sum2 = 0.0;
        for (int i = 0; i < n; ++i)
        {
            double w = optics::sampleWeight(optics::samplePhase(
                cs.sampler, cs.param, target, axis, glm::dvec2(rng.nextDouble(), rng.nextDouble())));
            sum += w;
            sum2 += w * w;
        }
        double mean = sum / n, var = std::max(0.0, sum2 / n - mean * mean);
        EXPECT_NEAR(mean, 1.0, 5.0 * std::sqrt(var / n) + 1e-12)
            << osgClouds::samplerName(cs.sampler) << " " << cs.param;
        if (cs.sampler == optics::CLOUDS_SAMPLER_MIXTURE)
        {
            EXPECT_LT(var, 1e-20);
        }
        if (cs.sampler == optics::CLOUDS_SAMPLER_UNIFORM_SPHERE)
            varUniform = var;
        if (cs.sampler == optics::CLOUDS_SAMPLER_SCHLICK && cs.param == 0.8)
            varSchlick = var;
    }
    // The paper's point: Schlick importance sampling beats uniform sampling of a forward lobe.
    EXPECT_LT(varSchlick, 0.1 * varUniform);
}

TEST(GpuCopy, FloatMatchesDoubleReference)
{
    // optics_gpu is the shader's arithmetic: within float precision of the double reference
    // for |k|, |g| <= 0.99 (the peak of a 0.99 lobe loses ~2 decimal digits to cos rounding).
    for (double a : kAsymmetries)
        for (double c : cosGrid())
        {
            float cf = float(c), af = float(a);
            double cd = double(cf), ad = double(af); // compare at the same (rounded) inputs
            double tol = std::fabs(a) > 0.95 ? 1e-4 : 2e-6;
            double s = optics::phaseSchlick(ad, cd), h = optics::phaseHG(ad, cd);
            EXPECT_NEAR(gpu::phaseSchlick(af, cf), s, tol * s) << a << " " << c;
            EXPECT_NEAR(gpu::phaseHG(af, cf), h, tol * h) << a << " " << c;
            EXPECT_NEAR(gpu::phaseRayleigh(cf), optics::phaseRayleigh(cd), 1e-6 * optics::phaseRayleigh(cd));
        }
}
