/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The scattered light of a relight: the sunlight that leaves the direct beam by scattering, and
// every order of scattering after it, traced as photons through the medium.
//
// Split with the direct light. The sweep (LightModel.cpp) keeps in the beam what scatters into
// the forward cone (CONE: the cone of half-angle coneHalfAngleDeg; FORWARD: the solid angle
// gamma; SINGLE: nothing), so the beam loses sigma_t (1 - a m) per metre, m the cell's phase mass
// in the cone. This is the similarity (delta-scaling) split of Joseph, Wiscombe and Weinman (1976)
// and of Harris and Lastra (2001) for the forward peak: the photons carry the rest. A cell emits
// sunlight as photons from a plane across the beam upstream of the grid (irradiance 1); a photon's
// first collision, in the scaled medium below, is where it leaves the beam, and only from then on
// is it tallied (the direct light before it is the sweep's). The medium is scaled: extinction
// sigma_t (1 - a m), albedo a (1 - m) / (1 - a m), phase function the cell's mixture outside the
// cone (renormalised), in which every scattering into the cone is folded into going straight on.
// With no cone (SINGLE) this is the full transport, emission from the first scattering.
//
// Estimator. Each flight's path length is tallied in every cell of the photon grid it crosses
// (the track-length estimator of the fluence: phi = sum w l / V, F = sum w l omega / V; the first
// and second flight after leaving the beam also on their own, phi_n and their flux along the
// beam, which the view pass draws as lobes about the beam; |F| from two halves, fluxOfHalves), weight
// w = the rectangle's area / photons, times the albedo at each collision, Russian roulette below a
// tenth of the start weight. The photon grid is the density grid in blocks of photonDownsample^3
// cells (the medium averaged as for a coarse light grid), or, for a small grid, split in 2 on
// every axis (the medium the view pass reconstructs, at each fine centre: LightModel::
// photonRefinement); flights are exact through its piecewise-constant cells (CellWalk, the path
// tracer's walk).
//
// No flicker, no dependence on threads. Photon i starts at point i of a rank-1 lattice over a
// rectangle across the beam, in a frame that turns smoothly with the sun, and takes every other
// random number from its own stream (photonSeed, i): the same photons every relight, so a small
// move of the sun moves each path a little instead of drawing new noise.
// Photons are tallied in a fixed number of chunks summed in order, whatever the thread count.
#include "lighting/ScatteredLight.h"

#include "common/CellWalk.h"

#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <osg/Timer>

#include <algorithm>
#include <cmath>
#include <limits>

namespace osgClouds
{

namespace
{
/** Chunks of photons with tallies of their own (summed in order at the end): at most 8, fewer
 *  when their tallies would pass 128 MB (the count depends on the grid only). */
const int kMaxChunks = 8;
const std::size_t kTallyBytes = std::size_t(128) << 20;
/** Scatterings after which a photon stops (in a medium of albedo 1 it only ends by leaving). */
const int kMaxCollisions = 100000;
/** Floats tallied a cell: phi, F, F of the odd photons alone (see fluxOfHalves), then phi and
 *  the flux along the beam of the first and of the second flight. */
const int kTally = 11;

/** The net flux from the tallies of two independent halves of the photons, even and odd. Their
 *  sum is the estimate of F, but its length is biased: noise adds to |F|^2 its variance, so where
 *  few photons pass the light is drawn too directional (with one lobe about F, g_s = |F| / phi,
 *  a cloud's top lit by light that turns back up came out dark). The product of the halves is
 *  an unbiased estimate of |F|^2 / 4 (their noises are independent); the flux keeps the
 *  direction of the sum and takes the length sqrt(max(0, 4 even . odd)), at most phi. */
glm::dvec3 fluxOfHalves(const glm::dvec3& even, const glm::dvec3& odd, double phi)
{
    const glm::dvec3 sum = even + odd;
    const double len = glm::length(sum);
    if (!(len > 0.0))
        return glm::dvec3(0.0);
    const double unbiased = std::sqrt(std::max(0.0, 4.0 * glm::dot(even, odd)));
    return sum * (std::min(unbiased, std::max(phi, 0.0)) / len);
}

/** The scaled medium the photons travel through, per cell of the photon grid. */
struct PhotonMedium
{
    std::vector<float> sigma;   // sigma_t (1 - a m)
    std::vector<float> albedo;  // a (1 - m) / (1 - a m)
    std::vector<float> lobeCdf; // per cell kMaxLobes: cumulative lobe choice w_l (1 - m_l), normalised
};

double cellVolume(const VolumeGrid& g, int k)
{
    return g.dx * g.dy * g.dz(k);
}

/** The cell's mixture outside the cone, drawn around the propagation direction dir. */
glm::dvec3 sampleOutsideCone(const LightInputs& in, const float* lobeCdf, const double* fc,
                             const glm::dvec3& dir, Pcg32& rng)
{
    const double ul = rng.nextDouble();
    int lobe = in.lobes - 1;
    for (int l = 0; l < in.lobes; ++l)
        if (ul < lobeCdf[l])
        {
            lobe = l;
            break;
        }
    // P(cos <= c) restricted to c <= cos_cone: u scaled into [0, F(cos_cone)].
    const double u = rng.nextDouble() * fc[lobe];
    const glm::dvec2 om = optics::cloudsInvCdfLobe(in.kind[lobe], in.param[lobe], u);
    return optics::cloudsDirection(dir, om, rng.nextDouble());
}

void lobeChoice(const LightInputs& in, std::size_t cell, const ForwardCone& cone, float* cdf, double& keep)
{
    float w[kMaxLobes];
    cellWeights(in, cell, w);
    double acc = 0.0, m = 0.0;
    for (int l = 0; l < in.lobes; ++l)
    {
        m += w[l] * cone.mass[l];
        acc += w[l] * (1.0 - cone.mass[l]);
        cdf[l] = float(acc);
    }
    for (int l = 0; l < in.lobes; ++l)
        cdf[l] = acc > 0.0 ? float(cdf[l] / acc) : float(l + 1) / float(in.lobes);
    cdf[in.lobes - 1] = 1.0f;
    keep = m;
}

// One pass of [1 2 1] / 4 along each axis over the 4 moments a cell, the edge cells repeated
// (so a constant field stays constant), in parallel over the lines of each axis.
void smoothMoments(float* m, const VolumeGrid& g, WorkerPool& pool)
{
    const int dims[3] = {g.nx, g.ny, g.nz};
    const std::size_t stride[3] = {1, std::size_t(g.nx), std::size_t(g.nx) * std::size_t(g.ny)};
    for (int a = 0; a < 3; ++a)
    {
        const int n = dims[a];
        if (n < 2)
            continue;
        const int b = a == 0 ? 1 : 0, c = a == 2 ? 1 : 2;
        const std::size_t lines = std::size_t(dims[b]) * std::size_t(dims[c]);
        pool.run(lines,
                 [&](std::size_t begin, std::size_t end)
                 {
                     std::vector<float> line(std::size_t(n) * 4);
                     for (std::size_t l = begin; l < end; ++l)
                     {
                         const std::size_t first =
                             (l % std::size_t(dims[b])) * stride[b] + (l / std::size_t(dims[b])) * stride[c];
                         for (int i = 0; i < n; ++i)
                             for (int q = 0; q < 4; ++q)
                                 line[std::size_t(i) * 4 + q] =
                                     m[(first + std::size_t(i) * stride[a]) * 4 + q];
                         for (int i = 0; i < n; ++i)
                         {
                             const std::size_t lo = std::size_t(std::max(i - 1, 0)) * 4,
                                               mid = std::size_t(i) * 4,
                                               hi = std::size_t(std::min(i + 1, n - 1)) * 4;
                             for (int q = 0; q < 4; ++q)
                                 m[(first + std::size_t(i) * stride[a]) * 4 + q] =
                                     0.25f * line[lo + q] + 0.5f * line[mid + q] + 0.25f * line[hi + q];
                         }
                     }
                 });
    }
}
} // namespace

ScatteredLight darkScatteredLight(const CloudVolume& volume, const LightModel& model)
{
    ScatteredLight out;
    const int r = model.photonRefinement(volume.getGrid());
    out.grid = r > 1 ? refinedGrid(volume.getGrid(), r)
                     : photonGrid(volume.getGrid(), model.photonFactor(volume.getGrid()));
    out.moments.assign(out.grid.voxelCount() * 4 * ScatteredLight::kBlocks, 0.0f);
    return out;
}

bool traceScatteredLight(const CloudVolume& volume, const osg::Vec3d& sun, const LightModel& model,
                         const ForwardCone& cone, WorkerPool& pool, const std::atomic<bool>* cancel,
                         LightPacer* pacer, ScatteredLight& out)
{
    const osg::Timer_t start = osg::Timer::instance()->tick();
    out = ScatteredLight();
    if (pacer)
        pacer->beforeSlab();

    // The photon grid and its scaled medium.
    LightInputs in;
    const int refinement = model.photonRefinement(volume.getGrid());
    if (refinement > 1)
        refineInputs(volume, refinement, in);
    else
        prepareInputs(volume, model.photonFactor(volume.getGrid()), in, true, pacer);
    const VolumeGrid& g = in.grid;
    const std::size_t n = g.voxelCount();
    out.grid = g;
    out.moments.assign(n * 4 * ScatteredLight::kBlocks, 0.0f);
    if (n == 0 || model.photons <= 0)
        return true;
    double fc[kMaxLobes];
    for (int l = 0; l < kMaxLobes; ++l)
        fc[l] = l < in.lobes ? 1.0 - cone.mass[l] : 1.0;
    PhotonMedium med;
    med.sigma.resize(n);
    med.albedo.resize(n);
    med.lobeCdf.resize(n * kMaxLobes);
    for (std::size_t c = 0; c < n; ++c)
    {
        double m = 0.0;
        lobeChoice(in, c, cone, &med.lobeCdf[c * kMaxLobes], m);
        const double a = std::clamp(double(in.albedo[c]), 0.0, 1.0);
        const double keep = 1.0 - a * m;
        med.sigma[c] = float(std::max(0.0, double(in.sigma[c]) * keep));
        med.albedo[c] = keep > 0.0 ? float(a * (1.0 - m) / keep) : 0.0f;
    }

    // The beam's sources: a rectangle across it holding the box's shadow, upstream of the box,
    // in a frame that turns smoothly with the sun (cloudsTangentDownward), so each lattice point
    // moves a little when the sun does.
    const cellwalk::GridAxes axes(g);
    const std::uint64_t N = std::uint64_t(model.photons);
    const glm::dvec3 beam(-sun.x(), -sun.y(), -sun.z());
    const glm::dvec3 e1 = glm::normalize(optics::cloudsTangentDownward(beam));
    const glm::dvec3 e2 = glm::cross(beam, e1);
    const osg::BoundingBoxd box = g.bounds();
    const glm::dvec3 centre(box.center().x(), box.center().y(), box.center().z());
    double spanU = 0.0, spanV = 0.0;
    for (int c = 0; c < 8; ++c)
    {
        const osg::Vec3d k = box.corner(c);
        const glm::dvec3 r = glm::dvec3(k.x(), k.y(), k.z()) - centre;
        spanU = std::max(spanU, 2.0 * std::fabs(glm::dot(r, e1)));
        spanV = std::max(spanV, 2.0 * std::fabs(glm::dot(r, e2)));
    }
    const double reach = box.radius() * 1.01;
    const double w0 = spanU * spanV / double(N); // irradiance 1 over the rectangle
    const double shift = Pcg32(model.photonSeed, 0x5ca7).nextDouble();
    const double shift2 = Pcg32(model.photonSeed, 0x5ca8).nextDouble();
    const double kGolden = 0.61803398874989484820;
    const double inf = std::numeric_limits<double>::infinity();
    std::vector<double> emitted(kMaxChunks, 0.0);
    const int kChunks =
        int(std::clamp<std::size_t>(kTallyBytes / (n * kTally * sizeof(float)), 1, kMaxChunks));
    std::vector<std::vector<float>> tallies(kChunks);
    for (std::vector<float>& tally : tallies)
        growInSlabs(tally, n * kTally, 0.0f, pacer);
    std::uint64_t collisions[kMaxChunks] = {0}, capped[kMaxChunks] = {0};

    // Photon i of chunk c: index c * perChunk + i; rounds of photons between cancel checks and
    // the pacer's slabs. A round is at least 16 photons of a chunk, at most 512 rounds: 32 rounds
    // of the default 2^16 photons in the thick 400 x 400 x 50 field were 40+ ms each on one
    // thread, longer than a paced frame's slice, and the rest of such a round ran beside the
    // render. Each chunk traces its photons in the same order whatever the rounds, so the result
    // does not depend on them.
    const std::uint64_t perChunk = (N + kChunks - 1) / kChunks;
    const int rounds = int(std::min<std::uint64_t>(512, std::max<std::uint64_t>(1, perChunk / 16)));
    for (int round = 0; round < rounds; ++round)
    {
        if (pacer)
            pacer->beforeSlab();
        if (cancel && cancel->load(std::memory_order_relaxed))
            return false;
        pool.run(std::size_t(kChunks),
                 [&](std::size_t cBegin, std::size_t cEnd)
                 {
                     for (std::size_t chunk = cBegin; chunk < cEnd; ++chunk)
                     {
                         float* tally = tallies[chunk].data();
                         const std::uint64_t first = chunk * perChunk;
                         const std::uint64_t last = std::min(N, first + perChunk);
                         const std::uint64_t span = last > first ? last - first : 0;
                         const std::uint64_t b = first + span * std::uint64_t(round) / std::uint64_t(rounds);
                         const std::uint64_t e =
                             first + span * std::uint64_t(round + 1) / std::uint64_t(rounds);
                         for (std::uint64_t photon = b; photon < e; ++photon)
                         {
                             Pcg32 rng(model.photonSeed, photon + 1);
                             const bool odd = (photon & 1) != 0;
                             // A point of the stratified lattice on the plane across the beam, upstream of
                             // the box, and its first collision (until then it is the direct light, the
                             // sweep's).
                             const double u = std::fmod((double(photon) + shift) / double(N), 1.0);
                             const double v = std::fmod(double(photon) * kGolden + shift2, 1.0);
                             const glm::dvec3 origin =
                                 centre + (u - 0.5) * spanU * e1 + (v - 0.5) * spanV * e2 - beam * reach;
                             double p[3] = {origin.x, origin.y, origin.z};
                             const double d0[3] = {beam.x, beam.y, beam.z};
                             double tau0 = -std::log(1.0 - rng.nextDouble());
                             bool entered = false;
                             std::size_t pc = 0;
                             double tFirst = 0.0;
                             axes.walk(p, d0, inf,
                                       [&](const cellwalk::CellSpan& s)
                                       {
                                           const double sig = med.sigma[s.index];
                                           const double need = sig * (s.t1 - s.t0);
                                           if (need >= tau0)
                                           {
                                               tFirst = s.t0 + tau0 / sig;
                                               pc = s.index;
                                               entered = true;
                                               return false;
                                           }
                                           tau0 -= need;
                                           return true;
                                       });
                             if (!entered)
                                 continue;
                             for (int a = 0; a < 3; ++a)
                                 p[a] += d0[a] * tFirst;
                             // The first scattering, out of the cone: what the beam loses there to the
                             // photons.
                             double w = w0 * med.albedo[pc];
                             emitted[chunk] += w;
                             if (!(w > 0.0))
                                 continue;
                             glm::dvec3 dir =
                                 sampleOutsideCone(in, &med.lobeCdf[pc * kMaxLobes], fc, beam, rng);
                             for (int bounce = 0;; ++bounce)
                             {
                                 if (bounce >= kMaxCollisions)
                                 {
                                     ++capped[chunk];
                                     break;
                                 }
                                 double tau = -std::log(1.0 - rng.nextDouble());
                                 bool hit = false;
                                 double tHit = 0.0;
                                 const double d[3] = {dir.x, dir.y, dir.z};
                                 const double along = glm::dot(dir, beam);
                                 const float wf = float(w);
                                 axes.walk(p, d, inf,
                                           [&](const cellwalk::CellSpan& s)
                                           {
                                               const double sig = med.sigma[s.index];
                                               const double len = s.t1 - s.t0;
                                               double l = len;
                                               const double need = sig * len;
                                               if (need >= tau)
                                               {
                                                   l = tau / sig;
                                                   tHit = s.t0 + l;
                                                   pc = s.index;
                                                   hit = true;
                                               }
                                               else
                                                   tau -= need;
                                               float* t = tally + s.index * kTally;
                                               const float wl = wf * float(l);
                                               t[0] += wl;
                                               t[1] += wl * float(d[0]);
                                               t[2] += wl * float(d[1]);
                                               t[3] += wl * float(d[2]);
                                               if (bounce < 2)
                                               {
                                                   t[7 + 2 * bounce] += wl;
                                                   t[8 + 2 * bounce] += wl * float(along);
                                               }
                                               if (odd)
                                               {
                                                   t[4] += wl * float(d[0]);
                                                   t[5] += wl * float(d[1]);
                                                   t[6] += wl * float(d[2]);
                                               }
                                               return !hit;
                                           });
                                 if (!hit)
                                     break;
                                 ++collisions[chunk];
                                 for (int a = 0; a < 3; ++a)
                                     p[a] += d[a] * tHit;
                                 w *= med.albedo[pc];
                                 if (w < 0.1 * w0)
                                 {
                                     if (rng.nextDouble() >= 0.5)
                                         break;
                                     w *= 2.0;
                                 }
                                 dir = sampleOutsideCone(in, &med.lobeCdf[pc * kMaxLobes], fc, dir, rng);
                             }
                         }
                     }
                 });
    }

    // Sum the chunks in order; per unit volume.
    for (int c = 0; c < kChunks; ++c)
    {
        out.emitted += emitted[c];
        out.collisions += collisions[c];
        out.capped += capped[c];
    }
    out.photons = N;
    const std::size_t layer = std::size_t(g.nx) * std::size_t(g.ny);
    // A few levels a slab under a pacer.
    const int levelsPerSlab = std::max(1, int(std::size_t(1 << 16) / std::max<std::size_t>(1, layer)));
    for (int k0 = 0; k0 < g.nz; k0 += levelsPerSlab)
    {
        if (pacer)
            pacer->beforeSlab();
        const int k1 = std::min(g.nz, k0 + levelsPerSlab);
        // Over the cells, not the levels: a slab may be a single level.
        const std::size_t first = std::size_t(k0) * layer;
        pool.run(std::size_t(k1 - k0) * layer,
                 [&](std::size_t cBegin, std::size_t cEnd)
                 {
                     for (std::size_t cell = first + cBegin; cell < first + cEnd; ++cell)
                     {
                         const double inv = 1.0 / cellVolume(g, int(cell / layer));
                         double s[kTally] = {0.0};
                         for (int c = 0; c < kChunks; ++c)
                             for (int q = 0; q < kTally; ++q)
                                 s[q] += tallies[c][cell * kTally + q];
                         out.moments[cell * 4] = float(s[0] * inv);
                         for (int q = 0; q < 4; ++q)
                             out.moments[(n + cell) * 4 + q] = float(s[7 + q] * inv);
                         const glm::dvec3 f = glm::dvec3(s[1], s[2], s[3]) * inv;
                         const glm::dvec3 odd = glm::dvec3(s[4], s[5], s[6]) * inv;
                         const glm::dvec3 f2 = fluxOfHalves(f - odd, odd, s[0] * inv);
                         for (int a = 0; a < 3; ++a)
                             out.moments[cell * 4 + 1 + a] = float(f2[a]);
                     }
                 });
    }
    for (int pass = 0; pass < model.photonSmoothing; ++pass)
        for (int block = 0; block < ScatteredLight::kBlocks; ++block)
            smoothMoments(out.moments.data() + n * 4 * std::size_t(block), g, pool);
    out.ms = osg::Timer::instance()->delta_m(start, osg::Timer::instance()->tick());
    return true;
}

bool averageScattered(ScatteredLight& fresh, const osg::Vec3d& freshSun, const LightModel& freshModel,
                      const ScatteredLight& previous, const osg::Vec3d& previousSun,
                      const LightModel& previousModel, int maxLights, double maxDegrees)
{
    if (maxLights < 2 || fresh.empty() || previous.empty() ||
        fresh.moments.size() != previous.moments.size() || fresh.grid.nx != previous.grid.nx ||
        fresh.grid.ny != previous.grid.ny || fresh.grid.nz != previous.grid.nz)
        return false;
    LightModel a = freshModel, b = previousModel;
    a.threads = b.threads = 0;
    if (!(a == b))
        return false;
    // A sun below the horizon has no scattered light (zeros, not a sweep): never averaged in or
    // onto, so dusk goes dark and dawn lights up at once.
    const double la = freshSun.length(), lb = previousSun.length();
    if (!(la > 0.0 && lb > 0.0) || freshSun.z() < 0.0 || previousSun.z() < 0.0)
        return false;
    const double cosine = std::clamp(freshSun * previousSun / (la * lb), -1.0, 1.0);
    if (!(std::acos(cosine) <= maxDegrees * M_PI / 180.0))
        return false;
    const int lights = std::min(std::max(1, previous.lights) + 1, maxLights);
    const float w = float(1.0 / double(lights));
    float* f = fresh.moments.data();
    const float* p = previous.moments.data();
    for (std::size_t i = 0, n = fresh.moments.size(); i < n; ++i)
        f[i] = p[i] + w * (f[i] - p[i]);
    fresh.lights = lights;
    return true;
}

} // namespace osgClouds
