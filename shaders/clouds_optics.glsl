// osgClouds optics: phase functions and direction samplers.
//
// This file is the one source of these formulas. The shaders include it (flattened into the
// embedded copy), and the C++ header <osgClouds/Optics> compiles it twice with GLM: once with
// real = double (osgClouds::optics, the CPU reference) and once with real = float
// (osgClouds::optics_gpu, bit-for-bit the arithmetic the shader asks for). It is therefore
// written in the common subset of GLSL 3.30 and C++17: no references, no constructors of
// structs, literals wrapped in real(...), no include guard (the C++ side includes it twice).
//
// Conventions (shared/docs/METHOD.md): cos_theta is the cosine between the incoming and the
// outgoing propagation directions, so theta = 0 is no deflection; every phase function is a
// density over the unit sphere (integrates to 1 over 4 pi sr); every sampler returns its own
// pdf, and value / pdf is the estimator weight.

#ifndef CLOUDS_CPP
#define real float
#define real2 vec2
#define real3 vec3
#define real4 vec4
#define CLOUDS_FN
#endif

const real CLOUDS_PI = real(3.14159265358979323846);
const real CLOUDS_INV_4PI = real(0.07957747154594766788);

// Largest |g| and |k| the formulas are evaluated at. At |k| = 1 the Schlick and
// Henyey-Greenstein lobes become Dirac deltas (0/0 in every closed form); 1 - 1e-6 keeps the
// lobe about 1.4e-3 rad wide, still several float quanta of cos_theta near 1, and makes every
// function continuous as |g| -> 1 (the value at 1 equals the value at the clamp).
const real CLOUDS_ASYMMETRY_MAX = real(0.999999);

// Phase-function kinds of a mixture lobe.
const int CLOUDS_PHASE_ISOTROPIC = 0;
const int CLOUDS_PHASE_RAYLEIGH = 1;
const int CLOUDS_PHASE_SCHLICK = 2;
const int CLOUDS_PHASE_HG = 3;

// Samplers.
const int CLOUDS_SAMPLER_UNIFORM_SPHERE = 0;
const int CLOUDS_SAMPLER_UNIFORM_CONE = 1;
const int CLOUDS_SAMPLER_SCHLICK = 2;
const int CLOUDS_SAMPLER_RAYLEIGH = 3;
const int CLOUDS_SAMPLER_HG = 4;
const int CLOUDS_SAMPLER_MIXTURE = 5;

// The paper's normalised mixture (eq. 5): up to four lobes, lobe i of kind[i] with shape
// parameter param[i] (k for Schlick, g for HG, unused otherwise) and weight beta[i] (its
// scattering coefficient). Negative or NaN weights count as zero.
struct PhaseMixture
{
    ivec4 kind;
    real4 param;
    real4 beta;
};

// A sampled direction: dir (unit), its cos_theta against the axis, value = the target phase
// function at dir, pdf = the sampler's density at dir (per steradian).
struct PhaseSample
{
    real3 dir;
    real cos_theta;
    real value;
    real pdf;
};

CLOUDS_FN real cloudsClampCos(real c)
{
    // dot() of two unit vectors can leave [-1, 1] by an ulp; NaN stays NaN and is caught by callers.
    return clamp(c, real(-1.0), real(1.0));
}

CLOUDS_FN real cloudsClampAsymmetry(real g)
{
    return clamp(g, -CLOUDS_ASYMMETRY_MAX, CLOUDS_ASYMMETRY_MAX);
}

CLOUDS_FN real phaseIsotropic()
{
    return CLOUDS_INV_4PI;
}

CLOUDS_FN real phaseRayleigh(real cos_theta)
{
    real c = cloudsClampCos(cos_theta);
    return real(3.0) * (real(1.0) + c * c) * (real(0.25) * CLOUDS_INV_4PI);
}

// Schlick: p = (1 - k^2) / (4 pi (1 - k cos)^2), k > 0 forward.
CLOUDS_FN real phaseSchlick(real k, real cos_theta)
{
    real kc = cloudsClampAsymmetry(k);
    real c = cloudsClampCos(cos_theta);
    // 1 - k^2 as (1 - k)(1 + k): no cancellation as |k| -> 1. 1 - k c >= 1 - |k| > 0.
    real d = real(1.0) - kc * c;
    return (real(1.0) - kc) * (real(1.0) + kc) * CLOUDS_INV_4PI / (d * d);
}

// Henyey-Greenstein: p = (1 - g^2) / (4 pi (1 + g^2 - 2 g cos)^(3/2)).
CLOUDS_FN real phaseHG(real g, real cos_theta)
{
    real gc = cloudsClampAsymmetry(g);
    real c = cloudsClampCos(cos_theta);
    // 1 + g^2 - 2 g c written as (1 - g)^2 + 2 g (1 - c): both terms >= 0 for g >= 0 and it
    // keeps its relative precision in the forward peak; for g < 0 use (1 + g)^2 - 2 g (1 + c).
    real d = gc >= real(0.0) ? (real(1.0) - gc) * (real(1.0) - gc) + real(2.0) * gc * (real(1.0) - c)
                             : (real(1.0) + gc) * (real(1.0) + gc) - real(2.0) * gc * (real(1.0) + c);
    return (real(1.0) - gc) * (real(1.0) + gc) * CLOUDS_INV_4PI / (d * sqrt(d));
}

// The k of the Schlick lobe that approximates an HG lobe of asymmetry g (Blasi, Le Saec and
// Schlick 1993, as used by Pharr and Humphreys): k = 1.55 g - 0.55 g^3, clamped like g.
CLOUDS_FN real schlickKFromG(real g)
{
    real gc = clamp(g, real(-1.0), real(1.0));
    return cloudsClampAsymmetry(real(1.55) * gc - real(0.55) * gc * gc * gc);
}

CLOUDS_FN real phaseLobe(int kind, real param, real cos_theta)
{
    if (kind == CLOUDS_PHASE_RAYLEIGH)
        return phaseRayleigh(cos_theta);
    if (kind == CLOUDS_PHASE_SCHLICK)
        return phaseSchlick(param, cos_theta);
    if (kind == CLOUDS_PHASE_HG)
        return phaseHG(param, cos_theta);
    return phaseIsotropic();
}

CLOUDS_FN real cloudsLobeWeight(real beta)
{
    // max() with NaN is implementation-defined in GLSL; compare explicitly so NaN -> 0.
    return beta > real(0.0) ? beta : real(0.0);
}

CLOUDS_FN real phaseMixtureWeightSum(PhaseMixture m)
{
    real s = real(0.0);
    for (int i = 0; i < 4; ++i)
        s += cloudsLobeWeight(m.beta[i]);
    return s;
}

// The four lobes' values at one angle, phaseLobe(kind[i], param[i], cos_theta): what a view ray,
// which has one scattering angle, evaluates once.
CLOUDS_FN real4 phaseLobeValues(ivec4 kind, real4 param, real cos_theta)
{
    real4 v;
    for (int i = 0; i < 4; ++i)
        v[i] = phaseLobe(kind[i], param[i], cos_theta);
    return v;
}

// Eq. 5 from the lobes' values at the angle: sum beta_i p_i / sum beta_i. With every weight zero
// the mixture is undefined; it is then isotropic, which keeps the normalisation (the medium
// scatters nothing there anyway). A lobe of weight 0 is left out, whatever its value.
CLOUDS_FN real phaseMixtureOfValues(real4 beta, real4 values)
{
    real s = real(0.0);
    real p = real(0.0);
    for (int i = 0; i < 4; ++i)
    {
        real w = cloudsLobeWeight(beta[i]);
        s += w;
        if (w > real(0.0))
            p += w * values[i];
    }
    if (!(s > real(0.0)))
        return phaseIsotropic();
    return p / s;
}

// Eq. 5 at cos_theta.
CLOUDS_FN real phaseMixture(PhaseMixture m, real cos_theta)
{
    return phaseMixtureOfValues(m.beta, phaseLobeValues(m.kind, m.param, cos_theta));
}

// ---------------------------------------------------------------------------------------------
// CDFs in cos_theta: F(c) = P(cos_theta <= c), each written without a division by k or g so
// that it is exact at k = 0 and stays accurate as |k| -> 1.

// Schlick: (1 - k^2)/(2k) (1/(1 - kc) - 1/(1 + k)) = (1 - k)(1 + c) / (2 (1 - kc)).
CLOUDS_FN real cdfSchlick(real k, real cos_theta)
{
    real kc = cloudsClampAsymmetry(k);
    real c = cloudsClampCos(cos_theta);
    return (real(1.0) - kc) * (real(1.0) + c) / (real(2.0) * (real(1.0) - kc * c));
}

// Henyey-Greenstein, with s = sqrt(1 + g^2 - 2gc): (1 - g)(1 + c) / (s (1 + g + s)).
CLOUDS_FN real cdfHG(real g, real cos_theta)
{
    real gc = cloudsClampAsymmetry(g);
    real c = cloudsClampCos(cos_theta);
    real d = gc >= real(0.0) ? (real(1.0) - gc) * (real(1.0) - gc) + real(2.0) * gc * (real(1.0) - c)
                             : (real(1.0) + gc) * (real(1.0) + gc) - real(2.0) * gc * (real(1.0) + c);
    real s = sqrt(d);
    return (real(1.0) - gc) * (real(1.0) + c) / (s * (real(1.0) + gc + s));
}

// Rayleigh: (c^3 + 3c + 4) / 8.
CLOUDS_FN real cdfRayleigh(real cos_theta)
{
    real c = cloudsClampCos(cos_theta);
    return (c * c * c + real(3.0) * c + real(4.0)) * real(0.125);
}

CLOUDS_FN real cdfLobe(int kind, real param, real cos_theta)
{
    if (kind == CLOUDS_PHASE_RAYLEIGH)
        return cdfRayleigh(cos_theta);
    if (kind == CLOUDS_PHASE_SCHLICK)
        return cdfSchlick(param, cos_theta);
    if (kind == CLOUDS_PHASE_HG)
        return cdfHG(param, cos_theta);
    return real(0.5) * (real(1.0) + cloudsClampCos(cos_theta));
}

CLOUDS_FN real cdfMixture(PhaseMixture m, real cos_theta)
{
    real s = phaseMixtureWeightSum(m);
    if (!(s > real(0.0)))
        return cdfLobe(CLOUDS_PHASE_ISOTROPIC, real(0.0), cos_theta);
    real f = real(0.0);
    for (int i = 0; i < 4; ++i)
    {
        real w = cloudsLobeWeight(m.beta[i]);
        if (w > real(0.0))
            f += w * cdfLobe(m.kind[i], m.param[i], cos_theta);
    }
    return f / s;
}

// ---------------------------------------------------------------------------------------------
// Inverse CDFs in cos_theta. Each takes u in [0, 1) and returns the pair
// (1 - cos_theta, 1 + cos_theta), computed separately so that neither end loses precision.

// Uniform sphere: cos = 2u - 1.
CLOUDS_FN real2 cloudsInvCdfUniform(real u)
{
    return real2(real(2.0) * (real(1.0) - u), real(2.0) * u);
}

// Schlick, the paper's eq. 6: cos = (2u + k - 1) / (2ku - k + 1). With den = 2ku - k + 1 =
// (1 - k)(1 - u) + (1 + k)u (a sum of non-negative terms, no cancellation at any k):
// 1 - cos = 2 (1 - k)(1 - u) / den and 1 + cos = 2 (1 + k) u / den.
CLOUDS_FN real cloudsSchlickDen(real k, real u)
{
    return (real(1.0) - k) * (real(1.0) - u) + (real(1.0) + k) * u;
}

CLOUDS_FN real2 cloudsInvCdfSchlick(real k, real u)
{
    real kc = cloudsClampAsymmetry(k);
    real den = cloudsSchlickDen(kc, u);
    return real2(real(2.0) * (real(1.0) - kc) * (real(1.0) - u) / den, real(2.0) * (real(1.0) + kc) * u / den);
}

// Rayleigh, exact: the CDF (c^3 + 3c + 4) / 8 = u is a depressed cubic with one real root;
// Cardano gives c = A - 1/A with A = cbrt(z + sqrt(z^2 + 1)), z = 4u - 2. The root is odd in z,
// so it is evaluated at |z| (no cancellation in z + sqrt(z^2 + 1)) and the sign restored.
CLOUDS_FN real2 cloudsInvCdfRayleigh(real u)
{
    real z = real(4.0) * u - real(2.0);
    real az = abs(z);
    real a = pow(az + sqrt(az * az + real(1.0)), real(1.0) / real(3.0));
    real c = clamp(a - real(1.0) / a, real(0.0), real(1.0));
    // 1 - c for c >= 0 from the identity c^3 + 3c = 2|z|; (1 - c)(c^2 + c + 4) = 4 - 2|z|.
    real one_minus = (real(4.0) - real(2.0) * az) / (c * c + c + real(4.0));
    if (z >= real(0.0))
        return real2(one_minus, real(2.0) - one_minus);
    return real2(real(2.0) - one_minus, one_minus);
}

// Henyey-Greenstein: with t = 2u - 1 and s = (1 - g^2) / (1 + g t) (s^2 = 1 + g^2 - 2 g cos),
// 1 - cos = (1 - g)(1 - t)(s + 1 - g) / (2 (1 + g t)) and
// 1 + cos = (1 + g)(1 + t)(1 + g + s) / (2 (1 + g t)); no division by g, so g = 0 is exact.
CLOUDS_FN real2 cloudsInvCdfHG(real g, real u)
{
    real gc = cloudsClampAsymmetry(g);
    real den = cloudsSchlickDen(gc, u); // 1 + g t, written without cancellation
    real s = (real(1.0) - gc) * (real(1.0) + gc) / den;
    real one_minus = (real(1.0) - gc) * (real(1.0) - u) * (s + real(1.0) - gc) / den;
    real one_plus = (real(1.0) + gc) * u * (real(1.0) + gc + s) / den;
    return real2(one_minus, one_plus);
}

// The inverse CDF of a lobe of the given kind (isotropic for an unknown kind).
CLOUDS_FN real2 cloudsInvCdfLobe(int kind, real param, real u)
{
    if (kind == CLOUDS_PHASE_RAYLEIGH)
        return cloudsInvCdfRayleigh(u);
    if (kind == CLOUDS_PHASE_SCHLICK)
        return cloudsInvCdfSchlick(param, u);
    if (kind == CLOUDS_PHASE_HG)
        return cloudsInvCdfHG(param, u);
    return cloudsInvCdfUniform(u);
}

// Uniform in the cone cos_theta >= cos_max: 1 - cos = (1 - u)(1 - cos_max), increasing in u
// like every other inverse CDF here.
CLOUDS_FN real2 cloudsInvCdfCone(real cos_max, real u)
{
    real w = real(1.0) - cloudsClampCos(cos_max);
    real one_minus = (real(1.0) - u) * w;
    return real2(one_minus, real(2.0) - one_minus);
}

// ---------------------------------------------------------------------------------------------
// Directions.

// An orthonormal basis around a unit axis n, without a branch on a threshold that could
// flip between neighbouring axes (Duff et al., "Building an Orthonormal Basis, Revisited",
// JCGT 6(1), 2017). Returns the first tangent; the second is cross(n, t1).
CLOUDS_FN real3 cloudsTangent(real3 n)
{
    real sgn = n.z >= real(0.0) ? real(1.0) : real(-1.0);
    real a = real(-1.0) / (sgn + n.z);
    real b = n.x * n.y * a;
    return real3(real(1.0) + sgn * n.x * n.x * a, sgn * b, -sgn * n.x);
}

// cos_theta from (1 - cos, 1 + cos), taken from whichever of the two is the smaller.
CLOUDS_FN real cloudsCosFrom(real2 omc_opc)
{
    return omc_opc.x < omc_opc.y ? real(1.0) - omc_opc.x : omc_opc.y - real(1.0);
}

// A tangent of n continuous over every n except n = +z: the same construction with the sign
// fixed. Directions of propagation of sunlight point down (n.z <= 0) for every sun above the
// horizon, so a pattern of directions built on this frame turns smoothly with the sun, through
// the horizontal, where cloudsTangent() flips.
CLOUDS_FN real3 cloudsTangentDownward(real3 n)
{
    real a = real(1.0) / max(real(1.0) - n.z, real(1e-30));
    real b = n.x * n.y * a;
    return real3(real(1.0) - n.x * n.x * a, -b, n.x);
}

// The direction at (1 - cos, 1 + cos) from axis, at azimuth 2 pi u_phi measured from the unit
// tangent t1.
CLOUDS_FN real3 cloudsDirectionInFrame(real3 axis, real3 t1, real2 omc_opc, real u_phi)
{
    real c = cloudsCosFrom(omc_opc);
    real sin_theta = sqrt(max(omc_opc.x * omc_opc.y, real(0.0)));
    real phi = real(2.0) * CLOUDS_PI * u_phi;
    real3 t2 = cross(axis, t1);
    return normalize(sin_theta * (cos(phi) * t1 + sin(phi) * t2) + c * axis);
}

// The direction at (1 - cos, 1 + cos) from axis, at azimuth 2 pi u_phi.
CLOUDS_FN real3 cloudsDirection(real3 axis, real2 omc_opc, real u_phi)
{
    return cloudsDirectionInFrame(axis, cloudsTangent(axis), omc_opc, u_phi);
}

// The sampler's density (per steradian) at cos_theta; sampler_param is cos_max for the cone,
// k for Schlick, g for HG.
CLOUDS_FN real samplerPdf(int sampler, real sampler_param, PhaseMixture target, real cos_theta)
{
    if (sampler == CLOUDS_SAMPLER_UNIFORM_CONE)
    {
        real w = real(1.0) - cloudsClampCos(sampler_param);
        // A cone of zero solid angle has no density; callers are warned by pdf = 0 with value > 0.
        if (!(w > real(0.0)) || cloudsClampCos(cos_theta) < cloudsClampCos(sampler_param))
            return real(0.0);
        return real(1.0) / (real(2.0) * CLOUDS_PI * w);
    }
    if (sampler == CLOUDS_SAMPLER_SCHLICK)
        return phaseSchlick(sampler_param, cos_theta);
    if (sampler == CLOUDS_SAMPLER_RAYLEIGH)
        return phaseRayleigh(cos_theta);
    if (sampler == CLOUDS_SAMPLER_HG)
        return phaseHG(sampler_param, cos_theta);
    if (sampler == CLOUDS_SAMPLER_MIXTURE)
        return phaseMixture(target, cos_theta);
    return phaseIsotropic();
}

// The sampler's CDF in cos_theta (the distribution of the cos_theta it returns).
CLOUDS_FN real samplerCdf(int sampler, real sampler_param, PhaseMixture target, real cos_theta)
{
    if (sampler == CLOUDS_SAMPLER_UNIFORM_CONE)
    {
        real cmax = cloudsClampCos(sampler_param);
        real c = cloudsClampCos(cos_theta);
        if (c >= real(1.0))
            return real(1.0);
        return c <= cmax ? real(0.0) : (c - cmax) / (real(1.0) - cmax);
    }
    if (sampler == CLOUDS_SAMPLER_SCHLICK)
        return cdfSchlick(sampler_param, cos_theta);
    if (sampler == CLOUDS_SAMPLER_RAYLEIGH)
        return cdfRayleigh(cos_theta);
    if (sampler == CLOUDS_SAMPLER_HG)
        return cdfHG(sampler_param, cos_theta);
    if (sampler == CLOUDS_SAMPLER_MIXTURE)
        return cdfMixture(target, cos_theta);
    return cdfLobe(CLOUDS_PHASE_ISOTROPIC, real(0.0), cos_theta);
}

// Draws a direction around axis (the propagation direction before scattering) with the given
// sampler, and evaluates the target mixture there. u.x picks cos_theta, u.y the azimuth; the
// mixture sampler also uses u.x to pick a lobe by its weight and rescales it, so two uniform
// numbers suffice for every sampler. u in [0, 1)^2.
CLOUDS_FN PhaseSample samplePhase(int sampler, real sampler_param, PhaseMixture target, real3 axis, real2 u)
{
    real2 om;
    real ux = clamp(u.x, real(0.0), real(1.0));
    if (sampler == CLOUDS_SAMPLER_UNIFORM_CONE)
        om = cloudsInvCdfCone(sampler_param, ux);
    else if (sampler == CLOUDS_SAMPLER_SCHLICK)
        om = cloudsInvCdfSchlick(sampler_param, ux);
    else if (sampler == CLOUDS_SAMPLER_RAYLEIGH)
        om = cloudsInvCdfRayleigh(ux);
    else if (sampler == CLOUDS_SAMPLER_HG)
        om = cloudsInvCdfHG(sampler_param, ux);
    else if (sampler == CLOUDS_SAMPLER_MIXTURE)
    {
        // Pick lobe i with probability beta_i / sum beta, then reuse the position of u.x inside
        // that lobe's interval as the lobe's own uniform number.
        real total = phaseMixtureWeightSum(target);
        int lobe = -1;
        real lobe_u = ux;
        if (total > real(0.0))
        {
            real x = ux * total;
            real acc = real(0.0);
            for (int i = 0; i < 4; ++i)
            {
                real w = cloudsLobeWeight(target.beta[i]);
                if (lobe < 0 && w > real(0.0) && (x < acc + w || i == 3))
                {
                    lobe = i;
                    lobe_u = clamp((x - acc) / w, real(0.0), real(1.0));
                }
                acc += w;
            }
            if (lobe < 0)
            {
                // Rounding left x at or past the last positive weight: take that lobe, at u = 1.
                for (int i = 0; i < 4; ++i)
                    if (cloudsLobeWeight(target.beta[i]) > real(0.0))
                        lobe = i;
                lobe_u = real(1.0);
            }
        }
        int kind = lobe >= 0 ? target.kind[lobe] : CLOUDS_PHASE_ISOTROPIC;
        real param = lobe >= 0 ? target.param[lobe] : real(0.0);
        om = cloudsInvCdfLobe(kind, param, lobe_u);
    }
    else
        om = cloudsInvCdfUniform(ux);

    PhaseSample s;
    s.dir = cloudsDirection(axis, om, clamp(u.y, real(0.0), real(1.0)));
    s.cos_theta = cloudsCosFrom(om);
    s.value = phaseMixture(target, s.cos_theta);
    s.pdf = samplerPdf(sampler, sampler_param, target, s.cos_theta);
    return s;
}

// The estimator weight value / pdf; zero where the sampler has no density (a cone of zero
// solid angle), so that such a sample contributes nothing instead of Inf or NaN.
CLOUDS_FN real sampleWeight(PhaseSample s)
{
    return s.pdf > real(0.0) ? s.value / s.pdf : real(0.0);
}

// ---------------------------------------------------------------------------------------------
// The direct light between the light grid's centres: its logarithm is interpolated
// (LightVolume::getLogRadiance), this turns it back; the darkest cells hold CLOUDS_DARK_LOG and
// read 0.
const real CLOUDS_DARK_LOG = real(-80.0);

CLOUDS_FN real cloudsLightFromLog(real log_light)
{
    return log_light > CLOUDS_DARK_LOG ? exp(log_light) : real(0.0);
}

// ---------------------------------------------------------------------------------------------
// Scattered light (the light volume's photon term): in-scattering of a part of the radiance
// field modelled as its fluence phi times a Henyey-Greenstein lobe of mean cosine g_s about an
// axis (cloudsScatteredLobes below: the first two flights about the beam). A lobe convolved with
// that part is the lobe "spread" by g_s: the Legendre coefficients multiply, and HG's are g^l, so
//   HG(g) spread by HG(g_s) = HG(g g_s) exactly,
//   Schlick(k) (an HG of g = schlickGFromK(k), the parameter g_lobe) -> Schlick(k(g g_s)),
//   Rayleigh (coefficients 1, 0, 1/10) -> (1 + g_s^2 (3 c^2 - 1) / 4) / (4 pi),
//   isotropic -> isotropic.
// cos_theta is between the axis and the direction the light leaves toward the eye.
CLOUDS_FN real phaseLobeSpread(int kind, real param, real g_lobe, real g_s, real cos_theta)
{
    if (kind == CLOUDS_PHASE_RAYLEIGH)
    {
        real c = cloudsClampCos(cos_theta);
        return (real(1.0) + real(0.25) * g_s * g_s * (real(3.0) * c * c - real(1.0))) * CLOUDS_INV_4PI;
    }
    if (kind == CLOUDS_PHASE_SCHLICK)
        return phaseSchlick(schlickKFromG(g_lobe * g_s), cos_theta);
    if (kind == CLOUDS_PHASE_HG)
        return phaseHG(param * g_s, cos_theta);
    return phaseIsotropic();
}

// The scattered light's mean cosine g_s = |F| / phi, in [0, CLOUDS_ASYMMETRY_MAX]; 0 without light.
CLOUDS_FN real cloudsScatteredSpread(real phi, real flux_length)
{
    return phi > real(0.0) ? min(flux_length / phi, CLOUDS_ASYMMETRY_MAX) : real(0.0);
}

// Every lobe's spread value at one angle (as phaseLobeValues).
CLOUDS_FN real4 phaseLobeSpreadValues(ivec4 kind, real4 param, real4 g_lobe, real g_s, real cos_theta)
{
    real4 v;
    for (int i = 0; i < 4; ++i)
        v[i] = phaseLobeSpread(kind[i], param[i], g_lobe[i], g_s, cos_theta);
    return v;
}

// The scattered light's in-scattering toward the eye, every lobe's value times the fluence it
// scatters (the caller mixes them with the step's weights, phaseMixtureOfValues). m = (phi, F) of
// all of it; flights = (phi_1, phi_1 g_1, phi_2, phi_2 g_2), its first two flights after leaving
// the beam (LightVolume's ScatteredLight); beam the unit direction the sunlight travels; dir the
// ray's, the light leaving toward the eye along -dir.
// One lobe of mean cosine |F| / phi about F hides how the field is made: light just scattered out
// of the beam is a narrow lobe about the beam, the rest a broad glow, and a lobe between the two
// sends too little light back toward the sun (from above a sunlit top 0.74x the path tracer, the
// physics suite). So the first two flights are lobes of their own about the beam (mean cosines
// g_1, g_2 as tallied, each lobe spread by HG(g_n) as phaseLobeSpread does), and the rest, of
// flux R = F - (phi_1 g_1 + phi_2 g_2) beam, is its first-order (P1) expansion: the radiance
// (phi_r + 3 R . w) / 4 pi, which a lobe of mean cosine g_l turns into
// phi_r (1 + 3 g_l |R| / phi_r cos) / 4 pi, cos between R and the light leaving, clamped at 0.
// (An HG lobe about R instead is too narrow where the rest is a hemisphere leaving a top: 1.39x
// the tracer on a resolved slab, against 1.09x for P1.)
CLOUDS_FN real4 cloudsScatteredLobes(real4 m, real4 flights, real3 beam, real3 dir, ivec4 kind, real4 param,
                                     real4 g_lobe)
{
    real phi = m.x;
    if (!(phi > real(0.0)))
        return real4(0.0);
    real phi1 = clamp(flights.x, real(0.0), phi);
    real phi2 = clamp(flights.z, real(0.0), phi - phi1);
    real g1 = phi1 > real(0.0) ? cloudsClampAsymmetry(flights.y / phi1) : real(0.0);
    real g2 = phi2 > real(0.0) ? cloudsClampAsymmetry(flights.w / phi2) : real(0.0);
    real cos_beam = cloudsClampCos(-dot(beam, dir));
    real3 rest = real3(m.y, m.z, m.w) - beam * (phi1 * g1 + phi2 * g2);
    real phi_rest = phi - phi1 - phi2;
    real rest_length = length(rest);
    real g_rest = cloudsScatteredSpread(phi_rest, rest_length);
    real cos_rest = rest_length > real(0.0) ? cloudsClampCos(-dot(rest, dir) / rest_length) : real(0.0);
    return phi1 * phaseLobeSpreadValues(kind, param, g_lobe, g1, cos_beam) +
           phi2 * phaseLobeSpreadValues(kind, param, g_lobe, g2, cos_beam) +
           phi_rest * max(real4(0.0), (real4(1.0) + real(3.0) * g_rest * cos_rest * g_lobe) * CLOUDS_INV_4PI);
}

// Aerial perspective (ReferenceRenderer item 9): the haze's optical depth over a straight segment
// t metres long between heights z0 and z1, through air whose extinction is baseDensity (1/m) at
// height 0 and falls off as exp(-height / H) (the aerosols' scale height; invScaleHeight = 1 / H,
// 0 for uniform air). The mean of the exponential over the segment is exp(-lo / H) (1 - e^-x) / x
// with lo the lower end and x = |z1 - z0| / H >= 0, which never overflows; the quotient is its
// series where x is small (no cancellation: the truncation is below 2e-10 there).
CLOUDS_FN real cloudsHazeDepth(real baseDensity, real invScaleHeight, real z0, real z1, real t)
{
    real lo = min(z0, z1) * invScaleHeight;
    real x = abs(z1 - z0) * invScaleHeight;
    real mean = x < real(0.1)
                    ? real(1.0) - x * (real(0.5) - x * (real(1.0) / real(6.0) -
                                                         x * (real(1.0) / real(24.0) -
                                                              x * (real(1.0) / real(120.0) - x / real(720.0)))))
                    : (real(1.0) - exp(-x)) / x;
    return baseDensity * exp(-max(lo, real(-80.0))) * t * mean;
}

// Sub-grid detail (ReferenceRenderer item 10, <osgClouds/CloudDetail>): the factor on the coarse
// extinction sigma for detail noise n in [0, 1] (mean 0.5), strength in [0, 1] (already faded by
// the level of detail) and invCore = 1 / the extinction above which the cloud counts as a thick
// core: 1 + a (2 n - 1), a = strength (1 - smoothstep(0, 1, sigma invCore)). Never negative; 1 on
// average over the noise.
CLOUDS_FN real cloudsDetailFactor(real sigma, real noise, real strength, real invCore)
{
    real x = clamp(sigma * invCore, real(0.0), real(1.0));
    real a = strength * (real(1.0) - x * x * (real(3.0) - real(2.0) * x));
    return real(1.0) + a * (real(2.0) * noise - real(1.0));
}

// The detail's level of detail: its strength where a pixel's footprint (metres) covers a share
// of the noise's finest features (featureSize metres): full below a quarter of a feature, none
// from one feature up (smoothstep between), so the detail fades before it would alias.
CLOUDS_FN real cloudsDetailFade(real footprint, real featureSize)
{
    real x = clamp((footprint / featureSize - real(0.25)) / real(0.75), real(0.0), real(1.0));
    return real(1.0) - x * x * (real(3.0) - real(2.0) * x);
}
