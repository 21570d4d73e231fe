/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The lighting pre-pass: sunlight reaching each light cell, by a sweep of slabs along the
// propagation direction of the sunlight.
//
// Discretisation. The sweep axis a is the one the sunlight crosses the most cells of per metre
// (|d_a| / spacing_a largest), so each step advances one cell and never skips one. Slabs are the
// planes of cell centres normal to a, visited in the direction of propagation d = -sun. The light
// at a cell centre x comes from the point x_up = x - d L on the previous slab's plane (L =
// centre spacing / |d_a|), bilinearly interpolated between that slab's four nearest centres;
// points outside the grid see the unattenuated sun (1). The optical depth of the step is the
// trapezoid tau = L (sigma_up + sigma_x) / 2 (half the step in each cell); the first step, from
// the face the light enters through, is L_entry sigma_x. Per step:
//   single:  I = T I_up,                                T = exp(-tau)
//   forward: I = E I_up,                                E = exp(-tau (1 - a m_gamma))
//   cone:    I = T I_up + (E_C - T) / m_C * S,          E_C = exp(-tau (1 - a m_C))
// where m_gamma, m_C are the phase function's mass in the forward solid angle gamma and in the
// cone C, and S = (1/N) sum_i f(theta_i) / pdf(theta_i) I(x - d_i L_i) estimates the integral of
// the phase function times the light arriving from the directions d_i of C (eq. 3).
// forward is Harris's recurrence I_k = g_{k-1} + T_{k-1} I_{k-1} written as the exact solution of
// its per-step equation dI/ds = -sigma_t (1 - a m_gamma) I, with m_gamma -> p(0) gamma (Harris's
// term) as gamma -> 0; the literal recurrence with tau p(0) gamma grows without bound once
// sigma_t dx p(0) gamma exceeds 1 - T (a forward Schlick lobe in a dense cell), this form cannot.
// In a homogeneous, uniformly lit slab every mode is exact: single gives exp(-sigma_t d),
// forward and cone exp(-sigma_t d (1 - a m)), whatever the step or the sampler.
// Error: bilinear interpolation diffuses the beam sideways by up to half a cell per step (the
// sharper the shadow edge across the beam, the larger); the trapezoid rule is exact for
// piecewise-linear extinction along the step. Both are resolution effects, shared by the
// converged model; the path tracer measures them.

#include <osgClouds/LightVolume>
#include <osgClouds/Optics>

#include "lighting/LightInputs.h"
#include "lighting/LightVolumeWriter.h"
#include "lighting/ScatteredLight.h"
#include "common/WorkerPool.h"

#include <osgClouds/Random>

#include <osg/Notify>
#include <osg/observer_ptr>
#include <osg/Timer>

#include <algorithm>
#include <map>
#include <utility>
#include <cmath>
#include <memory>
#include <mutex>
#include <sstream>

#define LC "[osgClouds::LightModel] "

namespace osgClouds
{

const int LightModel::kDefaultSampler = optics::CLOUDS_SAMPLER_SCHLICK;

std::string LightModel::validate() const
{
    std::ostringstream e;
    if (mode != SINGLE && mode != FORWARD && mode != CONE)
        e << "LightModel: unknown mode " << int(mode);
    else if (mode == CONE && sampler != optics::CLOUDS_SAMPLER_UNIFORM_CONE &&
             sampler != optics::CLOUDS_SAMPLER_SCHLICK && sampler != optics::CLOUDS_SAMPLER_MIXTURE)
        e << "LightModel: sampler " << sampler << " (" << samplerName(sampler)
          << ") is not one of cone (uniform in the cone), schlick (importance), mixture";
    else if (mode == CONE && (directions < 1 || directions > 65536))
        e << "LightModel: directions = " << directions << " is not in [1, 65536]";
    else if (mode == CONE && !(coneHalfAngleDeg > 0.0 && coneHalfAngleDeg <= 60.0))
        e << "LightModel: coneHalfAngleDeg = " << coneHalfAngleDeg << " is not in (0, 60]";
    else if (mode == FORWARD && !(forwardSolidAngle > 0.0 && forwardSolidAngle <= 2.0 * M_PI))
        e << "LightModel: forwardSolidAngle = " << forwardSolidAngle << " sr is not in (0, 2 pi]";
    else if (downsample < 1 || downsample > 64)
        e << "LightModel: downsample = " << downsample << " is not in [1, 64]";
    else if (threads < 0 || threads > 1024)
        e << "LightModel: threads = " << threads << " is not in [0, 1024]";
    else if (photons < 0 || photons > (1 << 26))
        e << "LightModel: photons = " << photons << " is not in [0, 2^26]";
    else if (photonDownsample < 0 || photonDownsample > 64)
        e << "LightModel: photonDownsample = " << photonDownsample << " is not in [0, 64]";
    else if (photonSmoothing < 0 || photonSmoothing > 8)
        e << "LightModel: photonSmoothing = " << photonSmoothing << " is not in [0, 8]";
    return e.str();
}

bool LightModel::operator==(const LightModel& rhs) const
{
    return mode == rhs.mode && sampler == rhs.sampler && directions == rhs.directions &&
           coneHalfAngleDeg == rhs.coneHalfAngleDeg && forwardSolidAngle == rhs.forwardSolidAngle &&
           downsample == rhs.downsample && seed == rhs.seed && threads == rhs.threads &&
           photons == rhs.photons && photonDownsample == rhs.photonDownsample &&
           photonSeed == rhs.photonSeed && photonSmoothing == rhs.photonSmoothing;
}

int LightModel::photonFactor(const VolumeGrid& grid) const
{
    if (photonDownsample > 0)
        return photonDownsample;
    for (int f = 1; f < 64; ++f)
        if (lightGrid(grid, f).voxelCount() <= kAutoPhotonCells)
            return f;
    return 64;
}

int LightModel::photonRefinement(const VolumeGrid& grid) const
{
    return photonDownsample == 0 && grid.voxelCount() > 0 && grid.voxelCount() * 8 <= kAutoPhotonCells ? 2
                                                                                                       : 1;
}

LightModel LightModel::converged(Mode m, int n)
{
    LightModel model;
    model.mode = m;
    model.sampler = optics::CLOUDS_SAMPLER_MIXTURE;
    model.directions = n;
    model.downsample = 1;
    return model;
}

const char* LightModel::modeName(Mode m)
{
    switch (m)
    {
    case SINGLE:
        return "single";
    case FORWARD:
        return "forward";
    case CONE:
        return "cone";
    }
    return "unknown";
}

bool LightModel::parseMode(const std::string& name, Mode& m)
{
    for (Mode candidate : {SINGLE, FORWARD, CONE})
        if (name == modeName(candidate))
        {
            m = candidate;
            return true;
        }
    return false;
}

LightVolume::LightVolume(const VolumeGrid& grid, std::vector<float> radiance, const osg::Vec3d& sunDirection,
                         const LightModel& model, ScatteredLight scattered, LightPacer* pacer)
    : _grid(grid), _radiance(std::move(radiance)), _sunDirection(sunDirection), _model(model),
      _scattered(std::move(scattered))
{
    _sunDirection.normalize();
    // Reserved, then filled: the fresh memory is first touched slab by slab (growInSlabs).
    _logRadiance.reserve(_radiance.size());
    const float darkLog = float(optics::CLOUDS_DARK_LOG), dark = std::exp(darkLog);
    const std::size_t slab = std::size_t(1) << 18;
    for (std::size_t c = 0; c < _radiance.size(); ++c)
    {
        if (pacer && c % slab == 0)
            pacer->beforeSlab();
        _logRadiance.push_back(_radiance[c] > dark ? std::log(_radiance[c]) : darkLog);
    }
}

LightVolume::~LightVolume() {}

namespace
{

// exp(-x) for x >= 0, flushed to zero before float denormals (x > 80: e^-80 = 1.8e-35), so that
// a dense volume costs no more than a thin one.
inline float attenuation(float x)
{
    return x > 80.0f ? 0.0f : std::exp(-x);
}

// One axis of the grid: cell centres and the two faces.
struct Axis
{
    std::vector<double> centre;
    double lo = 0.0, hi = 0.0;
    bool uniform = true;
};

Axis makeAxis(const VolumeGrid& g, int a)
{
    Axis ax;
    if (a == 2)
    {
        for (int k = 0; k < g.nz; ++k)
            ax.centre.push_back(g.origin.z() + 0.5 * (g.zLevels[k] + g.zLevels[k + 1]));
        ax.lo = g.origin.z() + g.zLevels.front();
        ax.hi = g.origin.z() + g.zLevels.back();
        ax.uniform = g.isUniformZ();
        return ax;
    }
    int n = a == 0 ? g.nx : g.ny;
    double o = a == 0 ? g.origin.x() : g.origin.y(), d = a == 0 ? g.dx : g.dy;
    for (int i = 0; i < n; ++i)
        ax.centre.push_back(o + (i + 0.5) * d);
    ax.lo = o;
    ax.hi = o + n * d;
    return ax;
}

// Where an upstream coordinate falls on a lateral axis: between centres i0 and i1 at weight t;
// past the last centre on the side the sunlight comes from, between that centre and the face
// (ghost: the light on that face is the unattenuated sun, 1); or outside the grid, where the step
// left the grid at fraction frac of its length (sunlit from there on).
struct Tap
{
    int i0 = 0, i1 = 0;
    float t = 0.0f;
    bool ghost = false;
    bool outside = false;
    float frac = 1.0f;
};

// shift = the axis component of the step back toward the sun (upstream = centre - shift).
void mapAxis(const Axis& ax, double shift, std::vector<Tap>& taps)
{
    const int n = int(ax.centre.size());
    taps.resize(n);
    // The face the sunlight enters through on this axis, if the step moves toward one.
    const double face = shift < 0.0 ? ax.hi : ax.lo;
    for (int j = 0; j < n; ++j)
    {
        const double u = ax.centre[j] - shift;
        Tap& tap = taps[j];
        tap = Tap();
        if (u < ax.lo || u > ax.hi)
        {
            tap.outside = true;
            tap.frac = float(std::clamp((ax.centre[j] - face) / shift, 0.0, 1.0));
            continue;
        }
        if (u > ax.centre.back() || u < ax.centre.front())
        {
            // Between the edge centre and the sunlit face: weight toward the face value.
            int edge = u > ax.centre.back() ? n - 1 : 0;
            tap.i0 = tap.i1 = edge;
            tap.ghost = true;
            tap.t = float(std::fabs(u - ax.centre[edge]) / std::fabs(face - ax.centre[edge]));
            tap.t = std::clamp(tap.t, 0.0f, 1.0f);
            continue;
        }
        int i0;
        if (ax.uniform && n > 1)
            i0 = int(std::floor((u - ax.centre[0]) / (ax.centre[1] - ax.centre[0])));
        else
            i0 = int(std::upper_bound(ax.centre.begin(), ax.centre.end(), u) - ax.centre.begin()) - 1;
        i0 = std::clamp(i0, 0, n - 1);
        int i1 = std::min(i0 + 1, n - 1);
        tap.i0 = i0;
        tap.i1 = i1;
        tap.t = i1 > i0 ? std::clamp(float((u - ax.centre[i0]) / (ax.centre[i1] - ax.centre[i0])), 0.0f, 1.0f)
                        : 0.0f;
    }
}

// Value of a slab buffer (n1 fast) along one row at a tap; a ghost tap weighs toward ghostValue
// (the face's own value), or, when ghostValue is NaN, toward the edge value (fields constant in
// the edge cell, like extinction).
inline float along(const float* row, const Tap& t, float ghostValue)
{
    float a = row[t.i0];
    float b = t.ghost ? (std::isnan(ghostValue) ? a : ghostValue) : row[t.i1];
    return a + t.t * (b - a);
}

// Bilinear value at the taps; outside the grid: outsideValue. faceValue: see along().
inline float bilinear(const float* slab, int n1, const Tap& t1, const Tap& t2, float outsideValue,
                      float faceValue)
{
    if (t1.outside || t2.outside)
        return outsideValue;
    float a = along(slab + std::size_t(t2.i0) * n1, t1, faceValue);
    if (t2.t == 0.0f)
        return a;
    float b = t2.ghost ? (std::isnan(faceValue) ? a : faceValue)
                       : along(slab + std::size_t(t2.i1) * n1, t1, faceValue);
    return a + t2.t * (b - a);
}

// The N directions of the cone estimator around the propagation direction d, each with its
// per-lobe weight p_l(theta) / pdf(theta), from a rank-1 (Fibonacci) lattice in [0,1)^2 shifted
// by the seed: stratified, so the estimate converges faster than 1/sqrt(N).
struct ConeSample
{
    osg::Vec3d dir;
    float q[kMaxLobes];
};

struct ConeSetup
{
    std::vector<ConeSample> samples;
    double mass[kMaxLobes] = {0, 0, 0, 0}; // phase mass of each lobe inside the cone
};

double latticeShift(std::uint32_t seed, std::uint32_t stream)
{
    Pcg32 rng(seed, stream);
    return rng.nextDouble();
}

ConeSetup makeCone(const LightInputs& in, const osg::Vec3d& d, const LightModel& model,
                   const glm::dvec4& meanBeta)
{
    ConeSetup cs;
    const double cosC = std::cos(model.coneHalfAngleDeg * M_PI / 180.0);
    double fc[kMaxLobes];
    for (int l = 0; l < in.lobes; ++l)
    {
        fc[l] = optics::cdfLobe(in.kind[l], in.param[l], cosC);
        cs.mass[l] = 1.0 - fc[l];
    }
    // The importance lobe: the volume's Schlick lobe (or the Schlick match of its HG lobe).
    double kImp = 0.0;
    for (int l = in.lobes - 1; l >= 0; --l)
        if (in.kind[l] == optics::CLOUDS_PHASE_SCHLICK)
            kImp = in.param[l];
        else if (in.kind[l] == optics::CLOUDS_PHASE_HG && kImp == 0.0)
            kImp = optics::schlickKFromG(in.param[l]);
    const double fImp = optics::cdfSchlick(kImp, cosC);
    double mixMass = 0.0, betaSum = 0.0;
    for (int l = 0; l < in.lobes; ++l)
    {
        mixMass += meanBeta[l] * cs.mass[l];
        betaSum += meanBeta[l];
    }

    const glm::dvec3 axis(d.x(), d.y(), d.z());
    const double s1 = latticeShift(model.seed, 1), s2 = latticeShift(model.seed, 2);
    const double golden = 0.61803398874989484820;
    const int n = model.directions;
    for (int i = 0; i < n; ++i)
    {
        double u1 = std::fmod((i + 0.5) / n + s1, 1.0);
        double u2 = std::fmod(i * golden + s2, 1.0);
        glm::dvec2 om;
        double pdf;
        if (model.sampler == optics::CLOUDS_SAMPLER_UNIFORM_CONE)
        {
            om = optics::cloudsInvCdfCone(cosC, u1);
            pdf = 1.0 / (2.0 * M_PI * (1.0 - cosC));
        }
        else if (model.sampler == optics::CLOUDS_SAMPLER_SCHLICK)
        {
            om = optics::cloudsInvCdfSchlick(kImp, fImp + u1 * (1.0 - fImp));
            pdf = optics::phaseSchlick(kImp, optics::cloudsCosFrom(om)) / (1.0 - fImp);
        }
        else
        {
            // Exact mixture restricted to the cone: lobe l with probability beta_l m_l / sum,
            // then lobe l's inverse CDF on [cos_C, 1].
            double x = u1 * mixMass, acc = 0.0, lu = 0.0;
            int lobe = in.lobes - 1;
            for (int l = 0; l < in.lobes; ++l)
            {
                double wl = meanBeta[l] * cs.mass[l];
                if (wl > 0.0 && x < acc + wl)
                {
                    lobe = l;
                    lu = (x - acc) / wl;
                    break;
                }
                acc += wl;
                lu = 1.0;
            }
            double uu = fc[lobe] + std::clamp(lu, 0.0, 1.0) * cs.mass[lobe];
            om = optics::cloudsInvCdfLobe(in.kind[lobe], in.param[lobe], uu);
            double c = optics::cloudsCosFrom(om), p = 0.0;
            for (int l = 0; l < in.lobes; ++l)
                p += meanBeta[l] * optics::phaseLobe(in.kind[l], in.param[l], c);
            pdf = (betaSum > 0.0 && mixMass > 0.0) ? p / mixMass : 0.0;
        }
        // Rounding can leave a sample a hair outside the cone; it stays, at its own density.
        glm::dvec3 dir =
            optics::cloudsDirectionInFrame(axis, glm::normalize(optics::cloudsTangentDownward(axis)), om, u2);
        double c = optics::cloudsCosFrom(om);
        ConeSample s;
        s.dir = osg::Vec3d(dir.x, dir.y, dir.z);
        for (int l = 0; l < kMaxLobes; ++l)
            s.q[l] = (l < in.lobes && pdf > 0.0) ? float(optics::phaseLobe(in.kind[l], in.param[l], c) / pdf)
                                                 : 0.0f;
        cs.samples.push_back(s);
    }
    return cs;
}
} // namespace

namespace
{
// The scattering-weighted mean lobe weights of the inputs (what the mixture sampler's cone is
// built for). A pass over every cell on one thread, reading the whole medium: a relight of the
// same volume again (the sun moved) takes it from a small cache keyed by the volume instead, so
// that the render does not lose memory bandwidth to it at the start of every relight. source is
// the volume the inputs are (null for downsampled inputs, which are not cached).
glm::dvec4 meanScatteringWeights(const LightInputs& in, const CloudVolume* source, LightPacer* pacer)
{
    struct Entry
    {
        osg::observer_ptr<const CloudVolume> volume;
        const CloudVolume* key;
        glm::dvec4 mean;
    };
    static std::mutex cacheMutex;
    static std::vector<Entry> cache;
    if (source)
    {
        std::lock_guard<std::mutex> lock(cacheMutex);
        cache.erase(
            std::remove_if(cache.begin(), cache.end(), [](const Entry& e) { return !e.volume.valid(); }),
            cache.end());
        for (const Entry& e : cache)
            if (e.key == source)
                return e.mean;
    }
    glm::dvec4 meanBeta(0.0);
    double total = 0.0;
    float w[kMaxLobes];
    const std::size_t n = in.grid.voxelCount();
    for (std::size_t cell = 0; cell < n; ++cell)
    {
        // A whole-volume pass on one thread: paced like the slabs, a block of cells at a time.
        if (pacer && (cell & 0xFFFF) == 0)
            pacer->beforeSlab();
        double s = double(in.sigma[cell]) * in.albedo[cell];
        if (!(s > 0.0))
            continue;
        cellWeights(in, cell, w);
        for (int l = 0; l < in.lobes; ++l)
            meanBeta[l] += s * w[l];
        total += s;
    }
    if (total > 0.0)
        meanBeta /= total;
    else
        meanBeta[0] = 1.0;
    if (source)
    {
        std::lock_guard<std::mutex> lock(cacheMutex);
        if (cache.size() >= 16)
            cache.erase(cache.begin());
        cache.push_back(Entry{osg::observer_ptr<const CloudVolume>(source), source, meanBeta});
    }
    return meanBeta;
}
} // namespace

LightResult computeLight(const CloudVolume& volume, const osg::Vec3d& sunDirection, const LightModel& model,
                         const std::atomic<bool>* cancel, LightPacer* pacer)
{
    LightResult result;
    osg::Timer_t start = osg::Timer::instance()->tick();
    result.error = model.validate();
    if (result.error.empty() && !(std::isfinite(sunDirection.x()) && std::isfinite(sunDirection.y()) &&
                                  std::isfinite(sunDirection.z()) && sunDirection.length2() > 0.0))
        result.error = "computeLight: the sun direction must be finite and non-zero";
    if (!result.error.empty())
    {
        OSG_WARN << LC << result.error << std::endl;
        return result;
    }
    osg::Vec3d sun = sunDirection / sunDirection.length();

    ScatteredLight scattered;
    auto finish = [&](const VolumeGrid& grid, std::vector<float>& radiance)
    {
        result.light = new LightVolume(grid, std::move(radiance), sun, model, std::move(scattered), pacer);
        LightVolumeWriter::setComputeMs(
            *result.light, osg::Timer::instance()->delta_m(start, osg::Timer::instance()->tick()));
        return result;
    };
    // The sun below the horizon: no direct light (the ambient sky is the renderer's), zeros on
    // the light grid, nothing of the volume read.
    if (sun.z() < 0.0)
    {
        const VolumeGrid grid = lightGrid(volume.getGrid(), model.downsample);
        std::vector<float> zeros(grid.voxelCount(), 0.0f);
        if (model.photons > 0)
            scattered = darkScatteredLight(volume, model);
        return finish(grid, zeros);
    }

    // A paced computation starts inside a slice of its caller's frame, preparation included.
    if (pacer)
        pacer->beforeSlab();
    LightInputs in;
    prepareInputs(volume, model.downsample, in, false, pacer);
    const VolumeGrid& g = in.grid;
    std::vector<float> radiance;
    growInSlabs(radiance, g.voxelCount(), 0.0f, pacer);
    if (g.voxelCount() == 0)
        return finish(g, radiance);

    const osg::Vec3d d = -sun; // propagation direction of the sunlight
    Axis axes[3] = {makeAxis(g, 0), makeAxis(g, 1), makeAxis(g, 2)};
    const int dims[3] = {g.nx, g.ny, g.nz};
    double meanSpacing[3] = {g.dx, g.dy, (axes[2].hi - axes[2].lo) / g.nz};
    int a = 0;
    for (int b = 1; b < 3; ++b)
        if (std::fabs(d[b]) / meanSpacing[b] > std::fabs(d[a]) / meanSpacing[a])
            a = b;
    const int b1 = a == 0 ? 1 : 0; // fast lateral axis of a slab buffer
    const int b2 = a == 2 ? 1 : 2; // slow lateral axis
    const int n1 = dims[b1], n2 = dims[b2], ns = dims[a];
    const bool forwardSweep = d[a] > 0.0;
    const double da = std::fabs(d[a]);

    // Cell index from (slab s, lateral p along b1, lateral q along b2).
    auto cellIndex = [&](int s, int p, int q)
    {
        int ijk[3];
        ijk[a] = s;
        ijk[b1] = p;
        ijk[b2] = q;
        return g.index(ijk[0], ijk[1], ijk[2]);
    };

    // Phase mass of each lobe in the forward solid angle (forward) or the cone (cone), and the
    // scattering-weighted mean lobe weights of the volume (for the mixture sampler).
    double lobeMass[kMaxLobes] = {0, 0, 0, 0};
    ConeSetup cone;
    if (model.mode == LightModel::FORWARD)
    {
        double cosGamma = 1.0 - model.forwardSolidAngle / (2.0 * M_PI);
        for (int l = 0; l < in.lobes; ++l)
            lobeMass[l] = 1.0 - optics::cdfLobe(in.kind[l], in.param[l], cosGamma);
    }
    else if (model.mode == LightModel::CONE)
    {
        const glm::dvec4 meanBeta =
            meanScatteringWeights(in, model.downsample == 1 ? &volume : nullptr, pacer);
        if (pacer)
            pacer->beforeSlab();
        cone = makeCone(in, d, model, meanBeta);
        for (int l = 0; l < in.lobes; ++l)
            lobeMass[l] = cone.mass[l];
    }
    const int nDir = int(cone.samples.size());
    const float kEdge = std::nanf(""); // extinction is constant up to the face
    // Directions within ~10 degrees of the slab plane cannot be followed to the previous slab
    // within a few cells; they take the main upstream value instead.
    const double minAxial = 0.17;

    const std::size_t slabCells = std::size_t(n1) * n2;
    std::vector<float> prevI(slabCells, 1.0f), curI(slabCells), prevSig(slabCells, 0.0f), curSig(slabCells),
        prevEff(slabCells, 0.0f), curEff(slabCells);
    std::vector<Tap> tap1, tap2;
    std::vector<std::vector<Tap>> coneTap1(nDir), coneTap2(nDir);
    std::vector<char> coneMain(nDir, 0);

    // The pool of the calling thread, kept between relights: a lighting worker relights again and
    // again, and starting threads (stacks mapped, the process's memory map locked) in the middle
    // of the render's frames would cost them time.
    // Its threads inherit the caller's scheduling when they start: one pool per scheduling (the
    // engine's worker priority; a paced relight's) and thread count: the engine's first
    // light takes every thread and the relights after it one fewer, and replacing the first pool
    // at the second relight (its threads joined beside the render's frames) made a frame of the
    // bench's sun run 1.5-1.7x the median, where keeping one thread count throughout gave 1.35x.
    thread_local std::map<std::pair<long, int>, std::unique_ptr<WorkerPool>> cachedPools;
    std::unique_ptr<WorkerPool>& cached =
        cachedPools[{callerScheduling(), resolveThreadCount(model.threads)}];
    if (!cached)
        cached.reset(new WorkerPool(model.threads));
    WorkerPool& pool = *cached;
    if (pacer)
        pacer->beforeSlab();
    for (int step = 0; step < ns; ++step)
    {
        if (pacer)
            pacer->beforeSlab();
        if (cancel && cancel->load(std::memory_order_relaxed))
        {
            result.cancelled = true;
            return result;
        }
        const int s = forwardSweep ? step : ns - 1 - step;
        const double centre = axes[a].centre[s];
        const double previous = step == 0 ? (forwardSweep ? axes[a].lo : axes[a].hi)
                                          : axes[a].centre[forwardSweep ? s - 1 : s + 1];
        const double h = std::fabs(centre - previous);
        const float L = float(h / da);
        mapAxis(axes[b1], d[b1] * L, tap1);
        mapAxis(axes[b2], d[b2] * L, tap2);
        for (int i = 0; i < nDir; ++i)
        {
            const osg::Vec3d& di = cone.samples[i].dir;
            coneMain[i] = !(di[a] * d[a] > 0.0 && std::fabs(di[a]) >= minAxial);
            if (coneMain[i])
                continue;
            double Li = h / std::fabs(di[a]);
            mapAxis(axes[b1], di[b1] * Li, coneTap1[i]);
            mapAxis(axes[b2], di[b2] * Li, coneTap2[i]);
        }
        const bool entry = step == 0;

        pool.run(std::size_t(n2),
                 [&](std::size_t qBegin, std::size_t qEnd)
                 {
                     float w[kMaxLobes];
                     for (int q = int(qBegin); q < int(qEnd); ++q)
                         for (int p = 0; p < n1; ++p)
                         {
                             const std::size_t cell = cellIndex(s, p, q);
                             const std::size_t local = std::size_t(q) * n1 + p;
                             const float sigma = in.sigma[cell];
                             float mass = 0.0f;
                             if (model.mode != LightModel::SINGLE && sigma > 0.0f)
                             {
                                 cellWeights(in, cell, w);
                                 for (int l = 0; l < in.lobes; ++l)
                                     mass += w[l] * float(lobeMass[l]);
                             }
                             const float eff = sigma * (1.0f - in.albedo[cell] * mass);
                             curSig[local] = sigma;
                             curEff[local] = eff;

                             // A step that leaves the grid sideways (or starts on the entry face) sees
                             // the sun beyond that point and only this cell's extinction before it.
                             const bool open = entry || tap1[p].outside || tap2[q].outside;
                             const float reach = std::min(tap1[p].frac, tap2[q].frac) * L;
                             const float up =
                                 open ? 1.0f : bilinear(prevI.data(), n1, tap1[p], tap2[q], 1.0f, 1.0f);
                             const float sigUp =
                                 open ? 0.0f : bilinear(prevSig.data(), n1, tap1[p], tap2[q], 0.0f, kEdge);
                             const float tau = open ? reach * sigma : 0.5f * L * (sigUp + sigma);
                             float value;
                             if (!(tau > 0.0f))
                                 value = up; // empty space: the light passes unchanged
                             else if (model.mode == LightModel::SINGLE)
                                 value = up * attenuation(tau);
                             else
                             {
                                 const float effUp =
                                     open ? 0.0f
                                          : bilinear(prevEff.data(), n1, tap1[p], tap2[q], 0.0f, kEdge);
                                 const float tauEff = open ? reach * eff : 0.5f * L * (effUp + eff);
                                 if (model.mode == LightModel::FORWARD || mass <= 0.0f)
                                     value = up * attenuation(tauEff);
                                 else
                                 {
                                     float acc[kMaxLobes] = {0, 0, 0, 0};
                                     for (int i = 0; i < nDir; ++i)
                                     {
                                         const float li = entry ? 1.0f
                                                          : coneMain[i]
                                                              ? up
                                                              : bilinear(prevI.data(), n1, coneTap1[i][p],
                                                                         coneTap2[i][q], 1.0f, 1.0f);
                                         for (int l = 0; l < in.lobes; ++l)
                                             acc[l] += cone.samples[i].q[l] * li;
                                     }
                                     float S = 0.0f;
                                     for (int l = 0; l < in.lobes; ++l)
                                         S += w[l] * acc[l];
                                     S /= float(nDir);
                                     const float T = attenuation(tau), E = attenuation(tauEff);
                                     value = T * up + (E - T) / mass * S;
                                 }
                             }
                             if (!(value >= 1e-30f))
                                 value = 0.0f; // also catches NaN from a broken input
                             curI[local] = value;
                             radiance[cell] = value;
                         }
                 });
        std::swap(prevI, curI);
        std::swap(prevSig, curSig);
        std::swap(prevEff, curEff);
    }
    if (model.photons > 0)
    {
        // What the sweep keeps in the beam, the photons do not carry.
        ForwardCone forward;
        for (int l = 0; l < in.lobes; ++l)
            forward.mass[l] = model.mode == LightModel::SINGLE ? 0.0 : lobeMass[l];
        if (!traceScatteredLight(volume, sun, model, forward, pool, cancel, pacer, scattered))
        {
            result.cancelled = true;
            return result;
        }
    }
    return finish(g, radiance);
}

} // namespace osgClouds
