// Hard cases of the optics core, one named test per case (the table is in tests/HARD_CASES.md).
// Every case asserts finite values, densities that integrate to one, samples inside their
// domain, and continuity as the parameter approaches its limit.
#include "OpticsTestUtil.h"

#include <osgClouds/reference/Numerics>
#include <osgClouds/Optics>

#include <cmath>
#include <limits>

using namespace testutil;
namespace gpu = osgClouds::optics_gpu;

namespace
{
// Relative difference, 0 when both are 0.
double relDiff(double a, double b)
{
    double m = std::max(std::fabs(a), std::fabs(b));
    return m == 0.0 ? 0.0 : std::fabs(a - b) / m;
}

// Everything a shape parameter at an extreme must satisfy, for a lobe kind (Schlick or HG)
// at parameter a: finite non-negative density on the whole cos grid in double and float,
// normalisation, CDF between 0 and 1 and monotone, valid samples at every u of the grid,
// inverse CDF consistent with the CDF, and the sample's pdf equal to the density at its cos.
void checkLobeAt(int kind, int sampler, double a)
{
    SCOPED_TRACE(std::string(osgClouds::phaseKindName(kind)) + " at " + std::to_string(a));
    optics::PhaseMixture m = lobe(kind, a);
    gpu::PhaseMixture mf = osgClouds::singleLobe<gpu::PhaseMixture>(kind, a);
    double prevCdf = -1.0;
    for (double c : cosGrid())
    {
        double p = optics::phaseLobe(kind, a, c);
        ASSERT_TRUE(std::isfinite(p)) << "cos " << c;
        EXPECT_GT(p, 0.0) << "cos " << c;
        float pf = gpu::phaseLobe(kind, float(a), float(c));
        ASSERT_TRUE(std::isfinite(pf)) << "float, cos " << c;
        EXPECT_GE(pf, 0.0f);
        double f = optics::cdfLobe(kind, a, c);
        ASSERT_TRUE(std::isfinite(f));
        EXPECT_GE(f, 0.0);
        EXPECT_LE(f, 1.0 + 1e-15);
        if (c > -1.0)
        {
            EXPECT_GE(f, prevCdf - 1e-15) << "CDF not monotone at cos " << c;
        }
        prevCdf = f;
    }
    EXPECT_NEAR(optics::cdfLobe(kind, a, -1.0), 0.0, 1e-15);
    EXPECT_NEAR(optics::cdfLobe(kind, a, 1.0), 1.0, 1e-12);
    // Quadrature nodes are doubles in cos_theta, so a lobe 1e-12 wide at cos = -1 (HG at
    // g = -0.999999) is sampled with 1e-4 relative error in its distance from the pole; the
    // normalisation then holds to 1e-6 rather than 1e-8.
    double integral = osgClouds::integrateOverSphere([&](double c) { return optics::phaseLobe(kind, a, c); });
    EXPECT_NEAR(integral, 1.0, std::fabs(a) < 0.9999 ? 1e-8 : 1e-6);

    const glm::dvec3 axis(0.0, 0.0, 1.0);
    for (double u : uGrid())
    {
        optics::PhaseSample s = optics::samplePhase(sampler, a, m, axis, glm::dvec2(u, 0.3));
        expectValidSample(s, axis);
        EXPECT_LE(relDiff(s.pdf, optics::phaseLobe(kind, a, s.cos_theta)), 1e-12);
        EXPECT_NEAR(optics::sampleWeight(s), 1.0, 1e-12);
        // The inverse CDF inverts the CDF. Stored as a double, cos_theta carries an absolute
        // error of an ulp (1.1e-16 near +-1), which the CDF's slope 2 pi p turns into an error in u.
        double slack = 2.0 * M_PI * s.pdf * 4.0 * std::numeric_limits<double>::epsilon();
        EXPECT_NEAR(optics::cdfLobe(kind, a, s.cos_theta), u, 1e-9 + slack) << "u " << u;
        gpu::PhaseSample sf =
            gpu::samplePhase(sampler, float(a), mf, glm::vec3(0, 0, 1), glm::vec2(float(u), 0.3f));
        EXPECT_TRUE(std::isfinite(sf.pdf) && sf.pdf > 0.0f) << "float sample pdf at u " << u;
        EXPECT_TRUE(std::isfinite(sf.cos_theta) && std::fabs(sf.cos_theta) <= 1.0f);
        EXPECT_NEAR(glm::length(sf.dir), 1.0f, 1e-6f);
    }
}

// f(a) approaches f(limit) as a -> limit: the density and the sampled cos at fixed u differ by
// no more than tol (relative for the density, absolute for cos).
void checkContinuity(int kind, int sampler, double a, double limit, double tol)
{
    SCOPED_TRACE(std::string(osgClouds::phaseKindName(kind)) + " from " + std::to_string(a) + " to " +
                 std::to_string(limit));
    for (double c : cosGrid())
        EXPECT_LE(relDiff(optics::phaseLobe(kind, a, c), optics::phaseLobe(kind, limit, c)), tol)
            << "cos " << c;
    const glm::dvec3 axis(0.0, 0.0, 1.0);
    for (double u : uGrid())
    {
        double c1 = optics::samplePhase(sampler, a, lobe(kind, a), axis, glm::dvec2(u, 0.0)).cos_theta;
        double c2 =
            optics::samplePhase(sampler, limit, lobe(kind, limit), axis, glm::dvec2(u, 0.0)).cos_theta;
        EXPECT_NEAR(c1, c2, 2.0 * tol) << "u " << u;
    }
}

const int SCHLICK = optics::CLOUDS_PHASE_SCHLICK;
const int HG = optics::CLOUDS_PHASE_HG;
const int S_SCHLICK = optics::CLOUDS_SAMPLER_SCHLICK;
const int S_HG = optics::CLOUDS_SAMPLER_HG;
} // namespace

// --- Schlick k at its extremes -----------------------------------------------------------------

TEST(HardCaseSchlick, KMinusOne)
{
    checkLobeAt(SCHLICK, S_SCHLICK, -1.0);
    // Clamped to -0.999999: identical to the value at the clamp, so continuous at the limit.
    checkContinuity(SCHLICK, S_SCHLICK, -0.999999, -1.0, 1e-12);
}

TEST(HardCaseSchlick, KMinusAlmostOne)
{
    checkLobeAt(SCHLICK, S_SCHLICK, -0.999999);
    // The backward peak holds the mass: P(cos < -0.99) is almost 1.
    EXPECT_GT(optics::cdfSchlick(-0.999999, -0.99), 0.9999);
}

TEST(HardCaseSchlick, KZero)
{
    checkLobeAt(SCHLICK, S_SCHLICK, 0.0);
    for (double c : cosGrid())
        EXPECT_DOUBLE_EQ(optics::phaseSchlick(0.0, c), optics::phaseIsotropic());
    // Eq. 6 at k = 0 is cos = 2u - 1.
    for (double u : uGrid())
        EXPECT_NEAR(optics::cloudsCosFrom(optics::cloudsInvCdfSchlick(0.0, u)), 2.0 * u - 1.0, 1e-15);
}

TEST(HardCaseSchlick, KTiny)
{
    checkLobeAt(SCHLICK, S_SCHLICK, 1e-8);
    checkContinuity(SCHLICK, S_SCHLICK, 1e-8, 0.0, 1e-7);
}

TEST(HardCaseSchlick, KAlmostOne)
{
    checkLobeAt(SCHLICK, S_SCHLICK, 0.999999);
    EXPECT_LT(optics::cdfSchlick(0.999999, 0.99), 1e-4);
}

TEST(HardCaseSchlick, KOne)
{
    checkLobeAt(SCHLICK, S_SCHLICK, 1.0);
    checkContinuity(SCHLICK, S_SCHLICK, 0.999999, 1.0, 1e-12);
}

// --- Henyey-Greenstein g at its extremes -------------------------------------------------------

TEST(HardCaseHG, GMinusOne)
{
    checkLobeAt(HG, S_HG, -1.0);
    checkContinuity(HG, S_HG, -0.999999, -1.0, 1e-12);
}

TEST(HardCaseHG, GMinusAlmostOne)
{
    checkLobeAt(HG, S_HG, -0.999999);
    EXPECT_GT(optics::cdfHG(-0.999999, -0.99), 0.99);
}

TEST(HardCaseHG, GZero)
{
    checkLobeAt(HG, S_HG, 0.0);
    for (double c : cosGrid())
        EXPECT_DOUBLE_EQ(optics::phaseHG(0.0, c), optics::phaseIsotropic());
}

TEST(HardCaseHG, GTiny)
{
    checkLobeAt(HG, S_HG, 1e-8);
    checkContinuity(HG, S_HG, 1e-8, 0.0, 1e-7);
}

TEST(HardCaseHG, GAlmostOne)
{
    checkLobeAt(HG, S_HG, 0.999999);
    EXPECT_LT(optics::cdfHG(0.999999, 0.99), 0.01);
}

TEST(HardCaseHG, GOne)
{
    checkLobeAt(HG, S_HG, 1.0);
    checkContinuity(HG, S_HG, 0.999999, 1.0, 1e-12);
}

TEST(HardCaseHG, GToKMappingAtExtremes)
{
    // k = 1.55g - 0.55g^3 reaches exactly +-1 at g = +-1 and is then clamped like k.
    for (double g : {-1.0, -0.999999, 0.0, 1e-8, 0.999999, 1.0})
    {
        double k = optics::schlickKFromG(g);
        EXPECT_TRUE(std::isfinite(k));
        EXPECT_LE(std::fabs(k), optics::CLOUDS_ASYMMETRY_MAX);
        EXPECT_EQ(std::signbit(k), std::signbit(g)) << g;
    }
    EXPECT_NEAR(optics::schlickKFromG(1e-8), 1.55e-8, 1e-20);
    EXPECT_DOUBLE_EQ(optics::schlickKFromG(1.0), optics::CLOUDS_ASYMMETRY_MAX);
    EXPECT_DOUBLE_EQ(optics::schlickKFromG(2.0), optics::CLOUDS_ASYMMETRY_MAX); // out of range: clamped
    EXPECT_TRUE(std::isfinite(optics::schlickKFromG(-7.0)));
}

// --- cos theta at +-1 and just outside -------------------------------------------------------

TEST(HardCaseCos, ForwardExactlyOne)
{
    EXPECT_DOUBLE_EQ(optics::phaseRayleigh(1.0), 6.0 / (16.0 * M_PI));
    EXPECT_NEAR(optics::phaseSchlick(0.5, 1.0), 0.75 / (4.0 * M_PI * 0.25), 1e-15);
    EXPECT_NEAR(optics::phaseHG(0.5, 1.0), 0.75 / (4.0 * M_PI * 0.125), 1e-15);
    EXPECT_DOUBLE_EQ(optics::cdfRayleigh(1.0), 1.0);
}

TEST(HardCaseCos, BackwardExactlyMinusOne)
{
    EXPECT_DOUBLE_EQ(optics::phaseRayleigh(-1.0), 6.0 / (16.0 * M_PI));
    EXPECT_NEAR(optics::phaseSchlick(0.5, -1.0), 0.75 / (4.0 * M_PI * 2.25), 1e-15);
    EXPECT_NEAR(optics::phaseHG(0.5, -1.0), 0.75 / (4.0 * M_PI * 3.375), 1e-15);
    EXPECT_DOUBLE_EQ(optics::cdfSchlick(0.5, -1.0), 0.0);
    EXPECT_DOUBLE_EQ(optics::cdfHG(0.5, -1.0), 0.0);
}

TEST(HardCaseCos, JustOutsideFromRounding)
{
    // dot() of unit vectors can exceed 1 by an ulp: treated as 1, never a larger density or NaN.
    double above = std::nextafter(1.0, 2.0), below = std::nextafter(-1.0, -2.0);
    for (int kind : {optics::CLOUDS_PHASE_RAYLEIGH, SCHLICK, HG})
    {
        EXPECT_DOUBLE_EQ(optics::phaseLobe(kind, 0.9, above), optics::phaseLobe(kind, 0.9, 1.0));
        EXPECT_DOUBLE_EQ(optics::phaseLobe(kind, 0.9, below), optics::phaseLobe(kind, 0.9, -1.0));
        EXPECT_DOUBLE_EQ(optics::cdfLobe(kind, 0.9, above), optics::cdfLobe(kind, 0.9, 1.0));
    }
    float abovef = std::nextafter(1.0f, 2.0f);
    EXPECT_EQ(gpu::phaseHG(0.999999f, abovef), gpu::phaseHG(0.999999f, 1.0f));
}

// --- u at 0 and at the largest value below 1 ----------------------------------------------------

TEST(HardCaseU, ZeroGivesBackward)
{
    const glm::dvec3 axis(0, 0, 1);
    for (int sampler :
         {optics::CLOUDS_SAMPLER_UNIFORM_SPHERE, S_SCHLICK, optics::CLOUDS_SAMPLER_RAYLEIGH, S_HG})
    {
        optics::PhaseSample s =
            optics::samplePhase(sampler, 0.9, lobe(SCHLICK, 0.9), axis, glm::dvec2(0.0, 0.0));
        expectValidSample(s, axis);
        EXPECT_DOUBLE_EQ(s.cos_theta, -1.0) << osgClouds::samplerName(sampler);
    }
}

TEST(HardCaseU, LargestBelowOne)
{
    const glm::dvec3 axis(0, 0, 1);
    const double u = 1.0 - std::ldexp(1.0, -24);
    for (int sampler : {optics::CLOUDS_SAMPLER_UNIFORM_SPHERE, S_SCHLICK, optics::CLOUDS_SAMPLER_RAYLEIGH,
                        S_HG, optics::CLOUDS_SAMPLER_UNIFORM_CONE})
    {
        double param = sampler == optics::CLOUDS_SAMPLER_UNIFORM_CONE ? 0.5 : -0.9;
        optics::PhaseSample s = optics::samplePhase(sampler, param, lobe(HG, -0.9), axis, glm::dvec2(u, u));
        expectValidSample(s, axis);
        EXPECT_GT(s.cos_theta, 0.99) << osgClouds::samplerName(sampler);
        EXPECT_LT(s.cos_theta, 1.0) << osgClouds::samplerName(sampler);
    }
    // In float, 1 - 2^-24 is the largest u below one: the cos of eq. 6 stays below 1 but finite.
    gpu::PhaseSample sf = gpu::samplePhase(gpu::CLOUDS_SAMPLER_SCHLICK, 0.0f,
                                           osgClouds::singleLobe<gpu::PhaseMixture>(SCHLICK, 0.0),
                                           glm::vec3(0, 0, 1), glm::vec2(1.0f - std::ldexp(1.0f, -24), 0.5f));
    EXPECT_TRUE(std::isfinite(sf.pdf));
    EXPECT_NEAR(sf.cos_theta, 1.0f, 1e-6f);
}

TEST(HardCaseU, OutsideUnitIntervalIsClamped)
{
    const glm::dvec3 axis(0, 0, 1);
    optics::PhaseSample lo = optics::samplePhase(S_HG, 0.7, lobe(HG, 0.7), axis, glm::dvec2(-0.5, -3.0));
    optics::PhaseSample hi = optics::samplePhase(S_HG, 0.7, lobe(HG, 0.7), axis, glm::dvec2(1.5, 7.0));
    expectValidSample(lo, axis);
    expectValidSample(hi, axis);
    EXPECT_DOUBLE_EQ(lo.cos_theta, -1.0);
    EXPECT_DOUBLE_EQ(hi.cos_theta, 1.0);
}

// --- beta weights of the mixture ----------------------------------------------------------------

TEST(HardCaseBeta, AllZeroIsIsotropic)
{
    optics::PhaseMixture m = osgClouds::rayleighSchlick<optics::PhaseMixture>(0.0, 0.0, 0.9);
    for (double c : cosGrid())
        EXPECT_DOUBLE_EQ(optics::phaseMixture(m, c), optics::phaseIsotropic());
    EXPECT_NEAR(osgClouds::integrateOverSphere([&](double c) { return optics::phaseMixture(m, c); }), 1.0,
                1e-12);
    const glm::dvec3 axis(0, 0, 1);
    for (double u : uGrid())
    {
        optics::PhaseSample s =
            optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, m, axis, glm::dvec2(u, u));
        expectValidSample(s, axis);
        EXPECT_DOUBLE_EQ(optics::sampleWeight(s), 1.0);
    }
}

TEST(HardCaseBeta, OneLobeOnly)
{
    // Only the Schlick lobe weighted: the mixture is exactly Schlick, and mixture sampling is
    // exactly Schlick sampling (same u -> same cos).
    optics::PhaseMixture m = osgClouds::rayleighSchlick<optics::PhaseMixture>(0.0, 3.0, 0.8);
    const glm::dvec3 axis(0, 0, 1);
    for (double c : cosGrid())
        EXPECT_NEAR(optics::phaseMixture(m, c), optics::phaseSchlick(0.8, c),
                    1e-15 * optics::phaseSchlick(0.8, c));
    for (double u : uGrid())
    {
        optics::PhaseSample a =
            optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, m, axis, glm::dvec2(u, 0.1));
        optics::PhaseSample b = optics::samplePhase(S_SCHLICK, 0.8, m, axis, glm::dvec2(u, 0.1));
        EXPECT_DOUBLE_EQ(a.cos_theta, b.cos_theta) << "u " << u;
        expectValidSample(a, axis);
    }
    // And only the Rayleigh lobe: exactly Rayleigh.
    optics::PhaseMixture r = osgClouds::rayleighSchlick<optics::PhaseMixture>(2.0, 0.0, 0.8);
    for (double c : cosGrid())
        EXPECT_NEAR(optics::phaseMixture(r, c), optics::phaseRayleigh(c), 1e-16);
}

TEST(HardCaseBeta, NegativeAndNaNWeightsCountAsZero)
{
    optics::PhaseMixture m = osgClouds::rayleighSchlick<optics::PhaseMixture>(-1.0, 1.0, 0.8);
    m.beta[2] = std::numeric_limits<double>::quiet_NaN();
    m.kind[2] = HG;
    m.beta[3] = -std::numeric_limits<double>::infinity();
    for (double c : cosGrid())
    {
        double p = optics::phaseMixture(m, c);
        ASSERT_TRUE(std::isfinite(p));
        EXPECT_NEAR(p, optics::phaseSchlick(0.8, c), 1e-15 * p);
    }
    const glm::dvec3 axis(0, 0, 1);
    for (double u : uGrid())
        expectValidSample(optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, m, axis, glm::dvec2(u, u)),
                          axis);
}

TEST(HardCaseBeta, TinyAndHugeWeights)
{
    // Weights spanning 600 orders of magnitude: the mixture stays a normalised density.
    optics::PhaseMixture m = osgClouds::rayleighSchlick<optics::PhaseMixture>(1e-300, 1e300, 0.5);
    EXPECT_NEAR(osgClouds::integrateOverSphere([&](double c) { return optics::phaseMixture(m, c); }), 1.0,
                1e-10);
    optics::PhaseMixture t = osgClouds::rayleighSchlick<optics::PhaseMixture>(1e-310, 0.0, 0.5); // denormal
    EXPECT_NEAR(osgClouds::integrateOverSphere([&](double c) { return optics::phaseMixture(t, c); }), 1.0,
                1e-10);
    const glm::dvec3 axis(0, 0, 1);
    for (double u : uGrid())
    {
        expectValidSample(optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, m, axis, glm::dvec2(u, u)),
                          axis);
        expectValidSample(optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, t, axis, glm::dvec2(u, u)),
                          axis);
    }
}

// --- the uniform cone ----------------------------------------------------------------------------

TEST(HardCaseCone, ZeroSolidAngleWeighsNothing)
{
    const glm::dvec3 axis(0, 0, 1);
    optics::PhaseSample s = optics::samplePhase(optics::CLOUDS_SAMPLER_UNIFORM_CONE, 1.0, lobe(HG, 0.5), axis,
                                                glm::dvec2(0.5, 0.5));
    EXPECT_DOUBLE_EQ(s.cos_theta, 1.0);
    EXPECT_EQ(s.pdf, 0.0);
    EXPECT_EQ(optics::sampleWeight(s), 0.0); // not Inf, not NaN
}

TEST(HardCaseCone, WholeSphereIsUniform)
{
    const glm::dvec3 axis(0, 0, 1);
    for (double u : uGrid())
    {
        optics::PhaseSample s = optics::samplePhase(optics::CLOUDS_SAMPLER_UNIFORM_CONE, -1.0, lobe(HG, 0.5),
                                                    axis, glm::dvec2(u, 0.5));
        expectValidSample(s, axis);
        EXPECT_NEAR(s.pdf, optics::phaseIsotropic(), 1e-15);
        EXPECT_NEAR(s.cos_theta, 2.0 * u - 1.0, 1e-15);
    }
}

TEST(HardCaseCone, HarrisForwardSolidAngle)
{
    // Harris's forward solid angle 0.09 sr: cos_max = 1 - 0.09 / (2 pi); every sample inside.
    double cosMax = 1.0 - 0.09 / (2.0 * M_PI);
    const glm::dvec3 axis = glm::normalize(glm::dvec3(1, 2, 3));
    for (double u : uGrid())
    {
        optics::PhaseSample s = optics::samplePhase(optics::CLOUDS_SAMPLER_UNIFORM_CONE, cosMax,
                                                    lobe(HG, 0.5), axis, glm::dvec2(u, u));
        expectValidSample(s, axis);
        EXPECT_GE(s.cos_theta, cosMax - 1e-15);
        EXPECT_NEAR(s.pdf, 1.0 / 0.09, 1e-9);
    }
}

// --- axes along which a tangent frame could fail --------------------------------------------------

TEST(HardCaseAxis, CoordinateAxesAndNearPoles)
{
    std::vector<glm::dvec3> axes = {{0, 0, 1},
                                    {0, 0, -1},
                                    {1, 0, 0},
                                    {-1, 0, 0},
                                    {0, 1, 0},
                                    {0, -1, 0},
                                    glm::normalize(glm::dvec3(1e-12, 0, -1)),
                                    glm::normalize(glm::dvec3(0, 1e-12, 1)),
                                    glm::normalize(glm::dvec3(1e-300, 1e-300, -1)),
                                    glm::normalize(glm::dvec3(1, 1, 1))};
    for (const glm::dvec3& n : axes)
    {
        glm::dvec3 t1 = optics::cloudsTangent(n);
        glm::dvec3 t2 = glm::cross(n, t1);
        EXPECT_NEAR(glm::length(t1), 1.0, 1e-12);
        EXPECT_NEAR(glm::dot(t1, n), 0.0, 1e-12);
        EXPECT_NEAR(glm::length(t2), 1.0, 1e-12);
        for (double u : {0.0, 0.3, 0.999})
            expectValidSample(optics::samplePhase(S_HG, 0.8, lobe(HG, 0.8), n, glm::dvec2(u, u)), n);
    }
}

TEST(HardCaseAxis, DownwardFrameIsContinuousThroughTheHorizontal)
{
    // The frame the lighting builds its cone pattern on: orthonormal for every downward or
    // horizontal axis, and continuous where cloudsTangent() flips (n.z = 0).
    for (double z : {-1.0, -0.7, -1e-5, -1e-300, 0.0, 1e-9, 0.5})
    {
        glm::dvec3 n = glm::normalize(glm::dvec3(0.8, -0.6, 0.0) * std::sqrt(std::max(0.0, 1.0 - z * z)) +
                                      glm::dvec3(0.0, 0.0, z));
        glm::dvec3 t = optics::cloudsTangentDownward(n);
        EXPECT_NEAR(glm::length(t), 1.0, 1e-12) << z;
        EXPECT_NEAR(glm::dot(t, n), 0.0, 1e-12) << z;
    }
    glm::dvec3 below = optics::cloudsTangentDownward(glm::normalize(glm::dvec3(1, 0.2, -1e-7)));
    glm::dvec3 level = optics::cloudsTangentDownward(glm::normalize(glm::dvec3(1, 0.2, 0.0)));
    glm::dvec3 above = optics::cloudsTangentDownward(glm::normalize(glm::dvec3(1, 0.2, 1e-7)));
    EXPECT_LT(glm::length(below - level), 1e-6);
    EXPECT_LT(glm::length(above - level), 1e-6);
}
