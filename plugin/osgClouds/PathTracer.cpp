// The Monte Carlo reference: full multiple scattering by path tracing, for a plane-parallel slab
// (validated against published tables) and for a CloudVolume (the reference images).
//
// One tracer core, tracePath<Medium, Tally>(), serves both media. A medium answers two questions:
// where does a photon leaving p along d make its next collision, given the optical depth it may
// travel (free-flight sampling, with the boundary of the medium), and what scatters there (albedo
// and phase mixture). A tally says what a collision and an escape are worth.
//
// Free-flight sampling is exact, with no majorant and no null collisions. The photon draws the
// optical depth it travels, tau* = -ln(1 - u) (exponentially distributed), and the medium converts
// that to a distance. The slab is homogeneous with sigma_t = 1, so the distance is tau* itself. A
// CloudVolume is piecewise constant per cell, so the walk goes cell by cell (Amanatides-Woo, the
// walk of CellWalk.h that CloudVolume::opticalDepth also uses) and subtracts sigma_t * length
// from tau* until the remainder ends inside a cell; the exponential transmittance through
// piecewise-constant cells is exactly the product of the cells' factors, so this samples the true
// free-path distribution. Delta tracking against a majorant would also be unbiased but wastes
// null collisions wherever a cloud is thinner than its majorant, which for real clouds (sparse,
// with dense cores) is most of the volume.
//
// The trilinear medium (PathTracerSettings::TRILINEAR) is the one the view pass samples
// (ReferenceRenderer item 4, GridSampler): no longer constant per cell, so there is no exact
// cell-by-cell inversion. Its natural cells are the dual cells, between two neighbouring planes of
// cell centres (the first and last on an axis from the box's face, where the field is clamped):
// inside one, each point blends the same eight centre values with weights linear along any line.
// Free flights use delta tracking (Woodcock tracking; see Novak et al., "Monte Carlo methods for
// volumetric light transport simulation", Computer Graphics Forum 37(2), 2018) under a majorant
// per dual cell, the largest of its eight centre values, which bounds every trilinear value in
// it (a convex blend). The walk goes dual cell by dual cell (CellWalk.h); in each, tentative
// collisions at rate majorant are accepted with probability sigma(x) / majorant, else the flight
// goes on; cells with majorant 0 are crossed at once, and at a cell's far side the flight
// restarts under the next majorant (the exponential has no memory). This samples the true
// free-path distribution of the trilinear field, so the tracer stays unbiased. A collision
// scatters with the trilinear albedo and lobe weights at its point (GridSampler, the same
// reconstruction). The optical depth toward the sun needs no sampling: along a line through a
// dual cell the trilinear extinction is a cubic in the distance, which two-point Gauss-Legendre
// integrates exactly. Deep in a cloud a shadow ray whose transmittance falls below
// kShadowTransmittance plays Russian roulette (kept with probability T / kShadowTransmittance at
// transmittance kShadowTransmittance), which ends most of them early and leaves every expectation
// unchanged; and an event worth little (a phase far below its isotropic value, as a forward
// lobe is in most directions) traces its shadow ray only after Russian roulette (SunTally).
//
// Scattering: the new direction comes from optics::samplePhase with the exact mixture sampler
// (CLOUDS_SAMPLER_MIXTURE): pick a lobe by its weight, invert its CDF; value / pdf is then exactly 1,
// so the throughput changes only by the albedo (implicit capture: the weight is multiplied by the
// albedo instead of killing the photon with probability 1 - albedo). From the third scattering on,
// Russian roulette keeps the photon with probability q = min(1, weight) and divides the weight by
// q, which leaves every expectation unchanged; as weight <= 1 it ends at exactly 1 for survivors.
//
// Images: a camera ray is a path started at the eye. At every collision, next-event estimation
// toward the sun adds weight * albedo * phase(cos(d, l)) * exp(-tau_sun) * 1 (irradiance 1),
// tau_sun the exact optical depth to the edge of the grid along the sun direction l
// (CloudVolume::opticalDepth). The sun is a delta light, so a path that escapes adds nothing
// (black background). cos(d, l) with d the path direction is the cosine between the light's
// propagation (-l) and the direction it then takes toward the eye (-d): theta = 0 is forward.
//
// Determinism: path i (slab) draws from Pcg32(seed', stream = i); pixel k (image) from
// Pcg32(seed', stream = k), its samples in order. Work goes in chunks of fixed size; each chunk's
// sums are formed in order and the chunks are reduced in index order, so the result is
// bit-identical for any thread count.
#include <osgClouds/GridSampling>
#include <osgClouds/PathTracer>
#include <osgClouds/Random>

#include "CellWalk.h"
#include "Format.h"
#include "WorkerPool.h"

#include <osg/Notify>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <mutex>
#include <sstream>
#include <thread>

#define LC "[osgClouds::PathTracer] "

namespace osgClouds
{

namespace
{
using glm::dvec3;

const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();

/** Scatterings before Russian roulette starts. */
const int kRouletteAfter = 3;
/** Largest path count accepted (slab total, image per pixel). */
const std::uint64_t kMaxPaths = 10000000000ull;
/** Largest slab optical thickness accepted. */
const double kMaxSlabTau = 1e4;
/** TRILINEAR: the majorants are raised by this factor, so a float blend rounding an ulp above
 *  its largest corner stays below them. */
const double kMajorantMargin = 1.0 + 1e-6;
/** TRILINEAR: transmittance below which a shadow ray plays Russian roulette. */
const double kShadowTransmittance = 1e-2;
/** TRILINEAR: an event worth less than this (weight * albedo * phase) traces its shadow ray
 *  after Russian roulette (SunTally): four times the isotropic phase value. Paths per second
 *  over squared noise on the bench's cumulus was within 5 % from 1 to 16 times it, 4 the best. */
const double kShadowWorth = 1.0 / M_PI;
/** 1 / sqrt(3): the two-point Gauss-Legendre nodes on [-1, 1]. */
const double kGaussNode = 0.57735026918962576451;


// SplitMix64 finaliser (Steele, Lea, Flood 2014): spreads a user seed such as 1, 2, 3 over the
// whole 64-bit state space, so neighbouring seeds do not start neighbouring sequences.
std::uint64_t mixSeed(std::uint64_t x)
{
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

/** The random stream of path (or pixel) index: the index is PCG's stream selector. */
Pcg32 streamFor(std::uint32_t seed, std::uint64_t index)
{
    return Pcg32(mixSeed(seed), index);
}

/** Exponentially distributed optical depth: u in [0, 1) so 1 - u is in (0, 1], never -ln 0. */
double sampleOpticalDepth(Pcg32& rng)
{
    return -std::log(1.0 - rng.nextDouble());
}

/** What a collision found: the point and what scatters there. */
struct Collision
{
    dvec3 p;
    double albedo = 0.0;
    optics::PhaseMixture phase;
};

// ---------------------------------------------------------------------------------------------
// The shared tracer core.

/** Follows one path from p along unit d. Medium::flight(p, d, rng, collision) samples the next
 *  collision (false: the photon leaves the medium). Tally::collide(p, d, collision, weight, rng)
 *  is called at every scattering event before the direction changes (weight before the albedo
 *  is applied),
 *  Tally::escape(d, weight, scatterings) when the photon leaves the medium. maxBounces < 0: no
 *  limit. A path whose tally cannot gain from later events (stopAfterLastBounce) ends at its last
 *  allowed scattering. */
template <class Medium, class Tally>
void tracePath(const Medium& medium, dvec3 p, dvec3 d, Pcg32& rng, int maxBounces, Tally& tally)
{
    double weight = 1.0;
    int scatterings = 0;
    Collision c;
    for (;;)
    {
        if (!medium.flight(p, d, rng, c))
        {
            tally.escape(d, weight, scatterings);
            return;
        }
        // A collision beyond the allowed number of scatterings ends the path (counted nowhere).
        if (maxBounces >= 0 && scatterings >= maxBounces)
            return;
        tally.collide(c.p, d, c, weight, rng);
        weight *= c.albedo;
        ++scatterings;
        if (!(weight > 0.0))
            return;
        if (Tally::stopAfterLastBounce && maxBounces >= 0 && scatterings >= maxBounces)
            return;
        if (scatterings >= kRouletteAfter && weight < 1.0)
        {
            const double q = weight;
            if (rng.nextDouble() >= q)
                return;
            weight = 1.0; // weight / q
        }
        const glm::dvec2 u(rng.nextDouble(), rng.nextDouble());
        const optics::PhaseSample s = optics::samplePhase(optics::CLOUDS_SAMPLER_MIXTURE, 0.0, c.phase, d, u);
        // value / pdf is 1 for the exact mixture sampler: the weight is unchanged.
        d = s.dir;
        p = c.p;
    }
}

// ---------------------------------------------------------------------------------------------
// Media.

/** Homogeneous slab 0 <= z <= tau, infinite in x and y, sigma_t = 1 (so depths are optical). */
class SlabMedium
{
public:
    SlabMedium(double tau, double albedo, const optics::PhaseMixture& phase)
        : _tau(tau), _albedo(albedo), _phase(phase)
    {
    }

    bool flight(const dvec3& p, const dvec3& d, Pcg32& rng, Collision& c) const
    {
        const double tauStar = sampleOpticalDepth(rng);
        // The photon leaves when the distance it may travel reaches the face it is heading for;
        // ">=" makes a zero-thickness slab transmit everything exactly.
        if (d.z > 0.0)
        {
            if (tauStar >= (_tau - p.z) / d.z)
                return false;
        }
        else if (d.z < 0.0)
        {
            if (tauStar >= p.z / -d.z)
                return false;
        }
        c.p = p + tauStar * d;
        c.p.z = std::min(std::max(c.p.z, 0.0), _tau);
        c.albedo = _albedo;
        c.phase = _phase;
        return true;
    }

private:
    double _tau;
    double _albedo;
    optics::PhaseMixture _phase;
};

/** A CloudVolume as a medium: exact free flight through its piecewise-constant cells. */
class VolumeMedium
{
public:
    /** The estimator it was validated with stays as it was, bit for bit: no roulette before a
     *  shadow ray (SunTally). */
    static const bool kShadowRayRoulette = false;

    explicit VolumeMedium(const CloudVolume& volume)
        : _volume(volume), _axes(volume.getGrid()), _sigma(volume.getExtinction().data()),
          _albedo(volume.getAlbedo().data())
    {
        dvec3 size;
        for (int a = 0; a < 3; ++a)
            size[a] = _axes.axis[a].hi() - _axes.axis[a].lo();
        // Shadow rays run to a point surely outside the grid; opticalDepth clips to the grid.
        _reach = 2.0 * glm::length(size) + 1.0;
    }

    bool flight(const dvec3& p, const dvec3& d, Pcg32& rng, Collision& c) const
    {
        double tauStar = sampleOpticalDepth(rng);
        // The cells along the ray in order (CellWalk.h); each takes sigma_t * length from tauStar
        // until what is left ends inside one, where the collision is. walk() is true exactly when
        // the visitor stopped it there.
        const double origin[3] = {p.x, p.y, p.z};
        const double dir[3] = {d.x, d.y, d.z};
        return _axes.walk(origin, dir, kInf,
                          [&](const cellwalk::CellSpan& span)
                          {
                              const double sigma = double(_sigma[span.index]);
                              const double depth = sigma * (span.t1 - span.t0);
                              if (!(tauStar < depth))
                              {
                                  tauStar -= depth;
                                  return true;
                              }
                              // depth > tauStar >= 0, so sigma > 0.
                              c.p = p + (span.t0 + tauStar / sigma) * d;
                              c.albedo = double(_albedo[span.index]);
                              c.phase = _volume.phaseMixture(span.i, span.j, span.k);
                              return false;
                          });
    }

    /** exp(-tau) toward the sun, tau the exact optical depth to the edge of the grid. */
    double sunTransmittance(const dvec3& p, const dvec3& sun, Pcg32&) const
    {
        const dvec3 far = p + _reach * sun;
        return std::exp(-_volume.opticalDepth(osg::Vec3d(p.x, p.y, p.z), osg::Vec3d(far.x, far.y, far.z)));
    }

    double opticalDepth(const dvec3& p, const dvec3& d, double length) const
    {
        const dvec3 b = p + length * d;
        return _volume.opticalDepth(osg::Vec3d(p.x, p.y, p.z), osg::Vec3d(b.x, b.y, b.z));
    }

private:
    const CloudVolume& _volume;
    cellwalk::GridAxes _axes;
    const float* _sigma = nullptr;
    const float* _albedo = nullptr;
    double _reach = 0.0;
};

/** A CloudVolume as the view pass samples it (PathTracerSettings::TRILINEAR): delta tracking
 *  and exact optical depths over the dual cells (the header of this file), walked by CellWalk.h
 *  over axes of their own: the box's faces and every cell centre between them. Holds pointers
 *  into its own boundary lists, so it is neither copied nor moved. */
class TrilinearMedium
{
public:
    static const bool kShadowRayRoulette = true;

    explicit TrilinearMedium(const CloudVolume& volume)
        : _sampler(volume.getGrid()), _lobes(volume.getLobes()), _dual(volume.getGrid()),
          _sigma(volume.getExtinction().data()), _albedo(volume.getAlbedo().data()),
          _weights(volume.getPhaseWeights().data())
    {
        const VolumeGrid& g = volume.getGrid();
        // Dual cell c on an axis spans from the centre of cell c - 1 to that of cell c, the first
        // and the last from the box's face (where the field is clamped): x and y as uniform axes
        // half a cell out (their outer halves beyond the box are never walked: every walk is
        // clipped to the box first), z likewise when its levels are uniform, else through the
        // level centres. (A point a rounding error on the other side of a dual boundary blends
        // the corners the two cells share with weights next to nothing on the others, so it
        // stays within its cell's majorant and kMajorantMargin.)
        _dual.axis[0] = cellwalk::GridAxis{g.nx + 1, g.origin.x() - 0.5 * g.dx, g.dx, nullptr};
        _dual.axis[1] = cellwalk::GridAxis{g.ny + 1, g.origin.y() - 0.5 * g.dy, g.dy, nullptr};
        if (g.isUniformZ())
        {
            const double dz = (g.zLevels.back() - g.zLevels.front()) / double(g.nz);
            _dual.axis[2] = cellwalk::GridAxis{g.nz + 1, g.origin.z() + g.zLevels.front() - 0.5 * dz, dz, nullptr};
        }
        else
        {
            _levels.push_back(g.zLevels.front());
            for (int k = 0; k < g.nz; ++k)
                _levels.push_back(0.5 * (g.zLevels[std::size_t(k)] + g.zLevels[std::size_t(k) + 1]));
            _levels.push_back(g.zLevels.back());
            _dual.axis[2] = cellwalk::GridAxis{g.nz + 1, g.origin.z(), 1.0, _levels.data()};
        }
        _dual.nx = std::size_t(g.nx + 1);
        _dual.nxy = std::size_t(g.nx + 1) * std::size_t(g.ny + 1);
        const osg::BoundingBoxd box = g.bounds();
        for (int a = 0; a < 3; ++a)
        {
            _lo[a] = box._min[a];
            _hi[a] = box._max[a];
        }

        // Each dual cell's majorant: the largest of the (up to) eight centres its points blend.
        const std::vector<float>& sigma = volume.getExtinction();
        _majorant.assign(_dual.nxy * std::size_t(g.nz + 1), 0.0f);
        for (int k = 0; k <= g.nz; ++k)
            for (int j = 0; j <= g.ny; ++j)
                for (int i = 0; i <= g.nx; ++i)
                {
                    float m = 0.0f;
                    for (int dk = -1; dk <= 0; ++dk)
                        for (int dj = -1; dj <= 0; ++dj)
                            for (int di = -1; di <= 0; ++di)
                                m = std::max(m, sigma[g.index(std::clamp(i + di, 0, g.nx - 1),
                                                              std::clamp(j + dj, 0, g.ny - 1),
                                                              std::clamp(k + dk, 0, g.nz - 1))]);
                    _majorant[_dual.index(i, j, k)] = m;
                }
        // A field equal in every cell blends to that value exactly (a + t (a - a) = a): it needs
        // no sampling.
        auto uniform = [](const std::vector<float>& field, std::size_t stride, std::size_t offset)
        {
            for (std::size_t i = offset; i < field.size(); i += stride)
                if (field[i] != field[offset])
                    return false;
            return true;
        };
        _uniform[0] = uniform(sigma, 1, 0);
        _uniform[1] = uniform(volume.getAlbedo(), 1, 0);
        for (int l = 0; l < _lobes.count; ++l)
            _uniform[2 + l] = uniform(volume.getPhaseWeights(), std::size_t(_lobes.count), std::size_t(l));
    }
    TrilinearMedium(const TrilinearMedium&) = delete;
    TrilinearMedium& operator=(const TrilinearMedium&) = delete;

    bool flight(const dvec3& p, const dvec3& d, Pcg32& rng, Collision& c) const
    {
        const double origin[3] = {p.x, p.y, p.z};
        const double dir[3] = {d.x, d.y, d.z};
        double tIn, tOut;
        if (!clip(origin, dir, kInf, tIn, tOut))
            return false;
        return _dual.walk(origin, dir, tOut,
                          [&](const cellwalk::CellSpan& span)
                          {
                              const double majorant = double(_majorant[span.index]) * kMajorantMargin;
                              if (!(majorant > 0.0) || !(span.t1 > tIn))
                                  return true;
                              for (double t = std::max(span.t0, tIn);;)
                              {
                                  t += sampleOpticalDepth(rng) / majorant;
                                  if (!(t < span.t1))
                                      return true;
                                  const dvec3 x = p + t * d;
                                  // A real collision with probability sigma / majorant, else a null one.
                                  if (rng.nextDouble() * majorant < sigmaAt(x))
                                  {
                                      scatterAt(x, c);
                                      return false;
                                  }
                              }
                          });
    }

    /** Exact transmittance toward the sun, with Russian roulette below kShadowTransmittance. */
    double sunTransmittance(const dvec3& p, const dvec3& sun, Pcg32& rng) const
    {
        double T = 1.0;
        integrate(p, sun, kInf,
                  [&](double tau)
                  {
                      T *= std::exp(-tau);
                      if (T < kShadowTransmittance)
                      {
                          if (rng.nextDouble() * kShadowTransmittance >= T)
                          {
                              T = 0.0;
                              return false;
                          }
                          T = kShadowTransmittance;
                      }
                      return true;
                  });
        return T;
    }

    double opticalDepth(const dvec3& p, const dvec3& d, double length) const
    {
        double sum = 0.0;
        integrate(p, d, length,
                  [&](double tau)
                  {
                      sum += tau;
                      return true;
                  });
        return sum;
    }

private:
    double sigmaAt(const dvec3& x) const
    {
        return double(_uniform[0] ? _sigma[0] : _sampler.sample(_sigma, osg::Vec3d(x.x, x.y, x.z)));
    }

    /** The parameter interval [t0, t1] of p + t d, t in [0, tMax], inside the grid's box, as
     *  cellwalk::GridAxes::clip does for the density cells. */
    bool clip(const double p[3], const double d[3], double tMax, double& t0, double& t1) const
    {
        t0 = 0.0;
        t1 = tMax;
        for (int a = 0; a < 3; ++a)
        {
            if (d[a] == 0.0)
            {
                if (!(p[a] >= _lo[a] && p[a] <= _hi[a]))
                    return false;
                continue;
            }
            double s0 = (_lo[a] - p[a]) / d[a];
            double s1 = (_hi[a] - p[a]) / d[a];
            if (s0 > s1)
                std::swap(s0, s1);
            t0 = std::max(t0, s0);
            t1 = std::min(t1, s1);
        }
        return t0 < t1;
    }

    void scatterAt(const dvec3& x, Collision& c) const
    {
        const osg::Vec3d xo(x.x, x.y, x.z);
        c.p = x;
        c.albedo = double(_uniform[1] ? _albedo[0] : _sampler.sample(_albedo, xo));
        c.phase.kind = _lobes.kind;
        c.phase.param = _lobes.param;
        c.phase.beta = glm::dvec4(0.0);
        for (int l = 0; l < _lobes.count; ++l)
            c.phase.beta[l] = double(_uniform[2 + l] ? _weights[l] : _sampler.sample(_weights, xo, _lobes.count, l));
    }

    /** Calls add(tau) with the optical depth of each dual cell with extinction that p + t d, t in
     *  [0, tMax], crosses, in order, until add returns false. */
    template <class Add> void integrate(const dvec3& p, const dvec3& d, double tMax, Add&& add) const
    {
        const double origin[3] = {p.x, p.y, p.z};
        const double dir[3] = {d.x, d.y, d.z};
        double tIn, tOut;
        if (!clip(origin, dir, tMax, tIn, tOut))
            return;
        _dual.walk(origin, dir, tOut,
                   [&](const cellwalk::CellSpan& cell)
                   {
                       const double t0 = std::max(cell.t0, tIn);
                       if (!(_majorant[cell.index] > 0.0f) || !(cell.t1 > t0))
                           return true;
                       const double mid = 0.5 * (t0 + cell.t1);
                       const double half = 0.5 * (cell.t1 - t0);
                       const double off = half * kGaussNode;
                       return add(half * (sigmaAt(p + (mid - off) * d) + sigmaAt(p + (mid + off) * d)));
                   });
    }

    GridSampler _sampler;
    PhaseLobes _lobes;
    std::vector<double> _levels;
    cellwalk::GridAxes _dual;
    /** The grid's box. */
    double _lo[3], _hi[3];
    std::vector<float> _majorant;
    const float* _sigma = nullptr;
    const float* _albedo = nullptr;
    const float* _weights = nullptr;
    /** Extinction, albedo and each lobe weight: the same in every cell. */
    bool _uniform[6] = {false, false, false, false, false, false};
};

// ---------------------------------------------------------------------------------------------
// Tallies.

/** Slab: each path puts its weight into R (leaves through z = 0) or T (through z = tau). */
struct SlabTally
{
    static const bool stopAfterLastBounce = false;
    double r = 0.0;
    double t = 0.0;
    bool direct = false;

    void collide(const dvec3&, const dvec3&, const Collision&, double, Pcg32&) {}
    void escape(const dvec3& d, double weight, int scatterings)
    {
        if (d.z < 0.0)
            r += weight;
        else
        {
            t += weight;
            direct = scatterings == 0;
        }
    }
};

/** Image: next-event estimation toward the sun at every collision, the transmittance the
 *  medium's (Medium::sunTransmittance). A medium with Medium::kShadowRayRoulette plays Russian
 *  roulette before the shadow ray of every event but a path's first: an event worth f = weight * albedo * phase at most (the
 *  transmittance is at most 1) traces its shadow ray with probability q = min(1, f / kShadowWorth)
 *  and counts it 1 / q times. A strongly forward phase is far below its isotropic value 1 / 4 pi
 *  in most directions, so most shadow rays are skipped, while the variance it adds, at most
 *  kShadowWorth f per event, is small beside that of the forward peak itself (Schlick k = 0.98:
 *  the mean of phase^2 over the sphere is 30 times its squared mean). */
template <class Medium> struct SunTally
{
    static const bool stopAfterLastBounce = true;
    const Medium* medium = nullptr;
    dvec3 sun;
    double radiance = 0.0;
    int events = 0;

    void collide(const dvec3& p, const dvec3& d, const Collision& c, double weight, Pcg32& rng)
    {
        const double cosTheta = optics::cloudsClampCos(glm::dot(d, sun));
        const double phase = optics::phaseMixture(c.phase, cosTheta);
        double f = weight * c.albedo * phase;
        // Not at a path's first event: that is the single scattering, one shadow ray a path.
        if (Medium::kShadowRayRoulette && events++ > 0 && f < kShadowWorth)
        {
            if (!(rng.nextDouble() * kShadowWorth < f))
                return;
            f = kShadowWorth;
        }
        radiance += f * medium->sunTransmittance(p, sun, rng);
    }
    void escape(const dvec3&, double, int) {}
};

// ---------------------------------------------------------------------------------------------
// Parallel chunks.

struct ChunkRun
{
    std::vector<char> done;
    bool cancelled = false;
    std::string error;
};

/** Runs work(i) for i in [0, n) on threads workers; stops taking chunks when *cancel is set.
 *  progress (if any) gets the fraction of chunks done, at most about 1000 times, under a lock. */
template <class Work>
ChunkRun runChunks(std::size_t n, int threads, const PathTracerSettings& settings, Work work)
{
    ChunkRun run;
    run.done.assign(n, 0);
    std::atomic<std::size_t> next(0);
    std::atomic<bool> stop(false);
    std::mutex lock;
    std::size_t finished = 0;
    std::size_t lastPermille = 0;
    auto worker = [&]()
    {
        for (;;)
        {
            if (stop.load() || (settings.cancel && settings.cancel->load()))
                return;
            const std::size_t i = next.fetch_add(1);
            if (i >= n)
                return;
            // Neither the work nor the caller's progress callback may throw out of a thread (that
            // would terminate the process): the first error is kept and the run stops.
            std::string failure;
            try
            {
                work(i);
                std::lock_guard<std::mutex> guard(lock);
                run.done[i] = 1;
                ++finished;
                // Reported at the first chunk, then at every 1/1000 step, and at the end.
                const std::size_t permille = finished * 1000 / n;
                if (settings.progress && (finished == 1 || permille != lastPermille || finished == n))
                {
                    lastPermille = permille;
                    settings.progress(double(finished) / double(n));
                }
            }
            catch (const std::exception& e)
            {
                failure = e.what();
            }
            catch (...)
            {
                failure = "unknown exception";
            }
            if (!failure.empty())
            {
                std::lock_guard<std::mutex> guard(lock);
                if (run.error.empty())
                    run.error = failure;
                stop = true;
                return;
            }
        }
    };
    const int count =
        int(std::min<std::size_t>(std::size_t(std::max(threads, 1)), std::max<std::size_t>(n, 1)));
    runConcurrently(count, worker);
    run.cancelled = settings.cancel && settings.cancel->load() && finished < n;
    return run;
}

std::string validateSettings(const PathTracerSettings& s)
{
    if (s.medium != PathTracerSettings::PIECEWISE_CONSTANT && s.medium != PathTracerSettings::TRILINEAR)
        return "medium = " + std::to_string(int(s.medium)) + " is not PIECEWISE_CONSTANT or TRILINEAR";
    if (s.paths < 1 || s.paths > kMaxPaths)
        return "paths = " + std::to_string(s.paths) + " is outside [1, " + std::to_string(kMaxPaths) + "]";
    if (s.maxBounces < -1)
        return "maxBounces = " + std::to_string(s.maxBounces) + " (use -1 for no limit, or >= 0)";
    if (s.threads < 0)
        return "threads = " + std::to_string(s.threads) + " is negative (0 = every hardware thread)";
    return std::string();
}

std::string validatePhase(const optics::PhaseMixture& m)
{
    for (int i = 0; i < 4; ++i)
    {
        const double beta = m.beta[i];
        const std::string lobe = "phase lobe " + std::to_string(i) + ": ";
        if (!std::isfinite(beta) || beta < 0.0)
            return lobe + "weight " + formatValue(beta) + " is not a finite number >= 0";
        if (beta == 0.0)
            continue;
        if (m.kind[i] < optics::CLOUDS_PHASE_ISOTROPIC || m.kind[i] > optics::CLOUDS_PHASE_HG)
            return lobe + "unknown kind " + std::to_string(m.kind[i]);
        const double param = m.param[i];
        if (!std::isfinite(param) || param < -1.0 || param > 1.0)
            return lobe + "parameter " + formatValue(param) + " is outside [-1, 1]";
    }
    return std::string();
}

/** Mean and sample standard error of the mean from a count, a sum and a sum of squares. */
void meanAndError(double n, double sum, double sum2, double& mean, double& se)
{
    if (!(n > 0.0))
    {
        mean = kNaN;
        se = kNaN;
        return;
    }
    mean = sum / n;
    if (n < 2.0)
    {
        se = kNaN;
        return;
    }
    const double var = std::max(0.0, (sum2 - sum * mean) / (n - 1.0));
    se = std::sqrt(var / n);
}

double elapsedMs(std::chrono::steady_clock::time_point start)
{
    return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
}

bool finite(const osg::Vec3d& v)
{
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

dvec3 toGlm(const osg::Vec3d& v)
{
    return dvec3(v.x(), v.y(), v.z());
}
} // namespace

// ---------------------------------------------------------------------------------------------
// ReferenceCamera

osg::Vec3d ReferenceCamera::rayDirection(int x, int y, double ox, double oy) const
{
    osg::Vec3d forward = center - eye;
    forward.normalize();
    osg::Vec3d right = forward ^ up;
    right.normalize();
    const osg::Vec3d trueUp = right ^ forward;
    const double tanHalf = std::tan(0.5 * osg::DegreesToRadians(fovyDeg));
    const double aspect = double(width) / double(height);
    // Image-plane coordinates at distance 1: x to the right, y up (row 0 is the top row).
    const double px = (2.0 * (double(x) + ox) / double(width) - 1.0) * tanHalf * aspect;
    const double py = (1.0 - 2.0 * (double(y) + oy) / double(height)) * tanHalf;
    osg::Vec3d dir = forward + right * px + trueUp * py;
    dir.normalize();
    return dir;
}

std::string ReferenceCamera::validate() const
{
    if (!finite(eye) || !finite(center) || !finite(up))
        return "camera: eye, center and up must be finite";
    if (width < 1 || height < 1 || width > 16384 || height > 16384)
        return "camera: size " + std::to_string(width) + " x " + std::to_string(height) +
               " is outside 1..16384 per side";
    if (!std::isfinite(fovyDeg) || !(fovyDeg > 0.0) || !(fovyDeg < 180.0))
        return "camera: fovyDeg = " + formatValue(fovyDeg) + " is outside (0, 180)";
    const osg::Vec3d forward = center - eye;
    const double len = forward.length();
    if (!(len > 0.0) || !std::isfinite(len))
        return "camera: eye and center coincide";
    const double upLen = up.length();
    if (!(upLen > 0.0) || !std::isfinite(upLen))
        return "camera: up is zero";
    // The right vector needs forward and up not parallel (sin of their angle > 1e-9).
    if (!((forward ^ up).length() > 1e-9 * len * upLen))
        return "camera: up is parallel to the view direction";
    return std::string();
}

// ---------------------------------------------------------------------------------------------
// Slab

SlabResult traceSlab(double albedo, double tau, const optics::PhaseMixture& phase,
                     const PathTracerSettings& settings, double mu0)
{
    const auto start = std::chrono::steady_clock::now();
    SlabResult result;
    std::string error;
    if (!std::isfinite(albedo) || albedo < 0.0 || albedo > 1.0)
        error = "albedo = " + formatValue(albedo) + " is outside [0, 1]";
    else if (!std::isfinite(tau) || tau < 0.0 || tau > kMaxSlabTau)
        error = "tau = " + formatValue(tau) + " is outside [0, " + formatValue(kMaxSlabTau) + "]";
    else if (!std::isfinite(mu0) || !(mu0 > 0.0) || mu0 > 1.0)
        error = "mu0 = " + formatValue(mu0) + " is outside (0, 1]";
    if (error.empty())
        error = validateSettings(settings);
    if (error.empty())
        error = validatePhase(phase);
    if (!error.empty())
    {
        result.error = "traceSlab: " + error;
        result.R = result.T = result.R_se = result.T_se = result.T_direct = result.A = kNaN;
        OSG_WARN << LC << result.error << std::endl;
        return result;
    }

    // Fixed chunks (a function of the path count only, never of the thread count): at least
    // 4096 paths each, at most 65536 chunks.
    const std::uint64_t paths = settings.paths;
    const std::uint64_t chunkPaths = std::max<std::uint64_t>(4096, (paths + 65535) / 65536);
    const std::size_t chunks = std::size_t((paths + chunkPaths - 1) / chunkPaths);
    struct Sums
    {
        double n = 0.0, r = 0.0, r2 = 0.0, t = 0.0, t2 = 0.0, direct = 0.0;
    };
    std::vector<Sums> sums(chunks);
    const SlabMedium medium(tau, albedo, phase);
    const double sinTheta0 = std::sqrt(std::max(0.0, (1.0 - mu0) * (1.0 + mu0)));
    const dvec3 dir0(sinTheta0, 0.0, mu0);
    const int maxBounces = settings.maxBounces;
    const std::uint32_t seed = settings.seed;

    ChunkRun run = runChunks(chunks, resolveThreadCount(settings.threads), settings,
                             [&](std::size_t c)
                             {
                                 const std::uint64_t begin = std::uint64_t(c) * chunkPaths;
                                 const std::uint64_t end = std::min(paths, begin + chunkPaths);
                                 Sums s;
                                 for (std::uint64_t i = begin; i < end; ++i)
                                 {
                                     Pcg32 rng = streamFor(seed, i);
                                     SlabTally tally;
                                     tracePath(medium, dvec3(0.0), dir0, rng, maxBounces, tally);
                                     s.r += tally.r;
                                     s.r2 += tally.r * tally.r;
                                     s.t += tally.t;
                                     s.t2 += tally.t * tally.t;
                                     s.direct += tally.direct ? 1.0 : 0.0;
                                 }
                                 s.n = double(end - begin);
                                 sums[c] = s;
                             });

    Sums total;
    for (std::size_t c = 0; c < chunks; ++c)
    {
        if (!run.done[c])
            continue;
        total.n += sums[c].n;
        total.r += sums[c].r;
        total.r2 += sums[c].r2;
        total.t += sums[c].t;
        total.t2 += sums[c].t2;
        total.direct += sums[c].direct;
    }
    result.paths = std::uint64_t(total.n);
    meanAndError(total.n, total.r, total.r2, result.R, result.R_se);
    meanAndError(total.n, total.t, total.t2, result.T, result.T_se);
    result.T_direct = total.n > 0.0 ? total.direct / total.n : kNaN;
    result.A = 1.0 - result.R - result.T;
    result.cancelled = run.cancelled;
    if (!run.error.empty())
        result.error = "traceSlab: " + run.error;
    result.ms = elapsedMs(start);
    OSG_INFO << LC << "slab albedo " << albedo << " tau " << tau << " mu0 " << mu0 << ": R " << result.R
             << " +- " << result.R_se << ", T " << result.T << " +- " << result.T_se << ", " << result.paths
             << " paths in " << result.ms << " ms" << (result.cancelled ? " (cancelled)" : "") << std::endl;
    return result;
}

// ---------------------------------------------------------------------------------------------
// Image

namespace
{
/** Empty when volume can be traced, otherwise what is wrong with it. */
std::string validateVolume(const CloudVolume& volume)
{
    const VolumeGrid& grid = volume.getGrid();
    const std::string g = grid.validate();
    if (!g.empty())
        return "volume: " + g;
    if (grid.voxelCount() == 0)
        return "volume: the grid has no cells";
    if (volume.getExtinction().size() != grid.voxelCount() || volume.getAlbedo().size() != grid.voxelCount() ||
        volume.getPhaseWeights().size() != grid.voxelCount() * std::size_t(volume.getLobes().count))
        return "volume: fields do not match the grid (was it made by CloudVolume::create?)";
    return std::string();
}

/** The pixels of an image through medium (one chunk per pixel, its samples drawn in order from
 *  the pixel's own stream). */
template <class Medium>
ChunkRun traceImage(const Medium& medium, const dvec3& sun, const ReferenceCamera& camera,
                    const PathTracerSettings& settings, ReferenceImage& image, std::atomic<bool>& unfinished)
{
    const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
    const dvec3 eye = toGlm(camera.eye);
    const std::uint64_t paths = settings.paths;
    const int maxBounces = settings.maxBounces;
    const std::uint32_t seed = settings.seed;
    const std::atomic<bool>* cancel = settings.cancel;
    return runChunks(pixels, resolveThreadCount(settings.threads), settings,
                     [&](std::size_t k)
                     {
                         const int x = int(k % std::size_t(camera.width));
                         const int y = int(k / std::size_t(camera.width));
                         Pcg32 rng = streamFor(seed, k);
                         double sum = 0.0, sum2 = 0.0;
                         std::uint64_t n = 0;
                         for (; n < paths; ++n)
                         {
                             // Long pixels look at the cancel flag now and then; an unfinished pixel
                             // stays NaN.
                             if ((n & 4095u) == 4095u && cancel && cancel->load())
                             {
                                 unfinished = true;
                                 return;
                             }
                             const double ox = rng.nextDouble();
                             const double oy = rng.nextDouble();
                             const dvec3 d = toGlm(camera.rayDirection(x, y, ox, oy));
                             SunTally<Medium> tally;
                             tally.medium = &medium;
                             tally.sun = sun;
                             tracePath(medium, eye, d, rng, maxBounces, tally);
                             sum += tally.radiance;
                             sum2 += tally.radiance * tally.radiance;
                         }
                         double mean, se;
                         meanAndError(double(n), sum, sum2, mean, se);
                         image.radiance[k] = float(mean);
                         image.stdError[k] = float(se);
                     });
}

/** How many of settings.paths free flights from p along unit d through medium make no
 *  collision within length. */
template <class Medium>
std::uint64_t flightsThrough(const Medium& medium, const dvec3& p, const dvec3& d, double length,
                             const PathTracerSettings& settings)
{
    std::uint64_t through = 0;
    Pcg32 rng = streamFor(settings.seed, 0);
    for (std::uint64_t n = 0; n < settings.paths; ++n)
    {
        Collision c;
        // No collision in the grid, or one beyond b: the photon reaches b.
        if (!medium.flight(p, d, rng, c) || glm::dot(c.p - p, d) > length)
            ++through;
    }
    return through;
}
} // namespace

ReferenceImage pathTraceImage(const CloudVolume& volume, const osg::Vec3d& sunDirection,
                              const ReferenceCamera& camera, const PathTracerSettings& settings)
{
    const auto start = std::chrono::steady_clock::now();
    ReferenceImage image;
    std::string error = camera.validate();
    if (error.empty())
        error = validateSettings(settings);
    if (error.empty() && (!finite(sunDirection) || !(sunDirection.length() > 0.0)))
        error = "sunDirection must be finite and non-zero";
    if (error.empty())
        error = validateVolume(volume);
    if (!error.empty())
    {
        image.error = "pathTraceImage: " + error;
        OSG_WARN << LC << image.error << std::endl;
        return image;
    }

    image.width = camera.width;
    image.height = camera.height;
    const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
    image.radiance.assign(pixels, std::numeric_limits<float>::quiet_NaN());
    image.stdError.assign(pixels, std::numeric_limits<float>::quiet_NaN());

    osg::Vec3d sunUnit = sunDirection;
    sunUnit.normalize();
    const dvec3 sun = toGlm(sunUnit);
    std::atomic<bool> unfinished(false);
    ChunkRun run;
    if (settings.medium == PathTracerSettings::TRILINEAR)
    {
        const TrilinearMedium medium(volume);
        run = traceImage(medium, sun, camera, settings, image, unfinished);
    }
    else
    {
        const VolumeMedium medium(volume);
        run = traceImage(medium, sun, camera, settings, image, unfinished);
    }
    image.cancelled = run.cancelled || unfinished.load();
    if (!run.error.empty())
        image.error = "pathTraceImage: " + run.error;
    image.ms = elapsedMs(start);
    OSG_INFO << LC << "image " << image.width << " x " << image.height << ", " << settings.paths
             << " paths per pixel in " << image.ms << " ms" << (image.cancelled ? " (cancelled)" : "")
             << std::endl;
    return image;
}

TransmittanceEstimate traceTransmittance(const CloudVolume& volume, const osg::Vec3d& a, const osg::Vec3d& b,
                                         const PathTracerSettings& settings)
{
    TransmittanceEstimate result;
    std::string error = validateSettings(settings);
    if (error.empty() && (!finite(a) || !finite(b)))
        error = "the segment's ends must be finite";
    if (error.empty())
        error = validateVolume(volume);
    if (!error.empty())
    {
        result.error = "traceTransmittance: " + error;
        return result;
    }
    const double length = (b - a).length();
    if (!(length > 0.0))
    {
        result.T = 1.0;
        return result;
    }
    const dvec3 p = toGlm(a), d = toGlm((b - a) / length);
    std::uint64_t through = 0;
    if (settings.medium == PathTracerSettings::TRILINEAR)
        through = flightsThrough(TrilinearMedium(volume), p, d, length, settings);
    else
        through = flightsThrough(VolumeMedium(volume), p, d, length, settings);
    result.paths = settings.paths;
    result.T = double(through) / double(settings.paths);
    result.se = std::sqrt(result.T * (1.0 - result.T) / double(settings.paths));
    return result;
}

double tracedOpticalDepth(const CloudVolume& volume, const osg::Vec3d& a, const osg::Vec3d& b,
                          PathTracerSettings::Medium medium)
{
    const std::vector<double> tau = tracedOpticalDepths(volume, {a}, {b}, medium);
    return tau.front();
}

std::vector<double> tracedOpticalDepths(const CloudVolume& volume, const std::vector<osg::Vec3d>& from,
                                        const std::vector<osg::Vec3d>& to, PathTracerSettings::Medium medium)
{
    std::vector<double> tau;
    if (from.size() != to.size())
        return tau;
    tau.assign(from.size(), 0.0);
    if (medium != PathTracerSettings::TRILINEAR)
    {
        for (std::size_t i = 0; i < from.size(); ++i)
            tau[i] = volume.opticalDepth(from[i], to[i]);
        return tau;
    }
    if (!validateVolume(volume).empty())
        return tau;
    const TrilinearMedium m(volume);
    for (std::size_t i = 0; i < from.size(); ++i)
    {
        const double length = (to[i] - from[i]).length();
        if (length > 0.0 && finite(from[i]) && finite(to[i]))
            tau[i] = m.opticalDepth(toGlm(from[i]), toGlm((to[i] - from[i]) / length), length);
    }
    return tau;
}

} // namespace osgClouds
