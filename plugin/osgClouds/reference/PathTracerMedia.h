// The path tracer's core (private to the node kit): its random streams, the path itself
// (tracePath, one walk of free flights and scatterings) and the media it walks through (a slab,
// the volume's cells as they are, the volume trilinear). PathTracer.cpp runs them.
#ifndef OSGCLOUDS_PATHTRACERMEDIA_H
#define OSGCLOUDS_PATHTRACERMEDIA_H

#include <osgClouds/CloudVolume>
#include <osgClouds/GridSampling>
#include <osgClouds/Optics>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/Random>

#include "common/CellWalk.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

namespace osgClouds
{
namespace pathtracer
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
inline std::uint64_t mixSeed(std::uint64_t x)
{
    x += 0x9e3779b97f4a7c15ull;
    x = (x ^ (x >> 30)) * 0xbf58476d1ce4e5b9ull;
    x = (x ^ (x >> 27)) * 0x94d049bb133111ebull;
    return x ^ (x >> 31);
}

/** The random stream of path (or pixel) index: the index is PCG's stream selector. */
inline Pcg32 streamFor(std::uint32_t seed, std::uint64_t index)
{
    return Pcg32(mixSeed(seed), index);
}

/** Exponentially distributed optical depth: u in [0, 1) so 1 - u is in (0, 1], never -ln 0. */
inline double sampleOpticalDepth(Pcg32& rng)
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
            _dual.axis[2] =
                cellwalk::GridAxis{g.nz + 1, g.origin.z() + g.zLevels.front() - 0.5 * dz, dz, nullptr};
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
            c.phase.beta[l] =
                double(_uniform[2 + l] ? _weights[l] : _sampler.sample(_weights, xo, _lobes.count, l));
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

} // namespace pathtracer
} // namespace osgClouds

#endif
