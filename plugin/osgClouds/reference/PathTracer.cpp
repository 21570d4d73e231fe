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
#include <osgClouds/Optics>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/Random>
#include <osgClouds/reference/ReferenceRenderer>

#include "common/Format.h"
#include "reference/PathTracerMedia.h"
#include "common/WorkerPool.h"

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
using namespace pathtracer;
using glm::dvec3;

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
 *  roulette before the shadow ray of every event but a path's first: an event worth f = weight * albedo *
 * phase at most (the transmittance is at most 1) traces its shadow ray with probability q = min(1, f /
 * kShadowWorth) and counts it 1 / q times. A strongly forward phase is far below its isotropic value 1 / 4 pi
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
            return lobe + "weight " + formatNumber(beta) + " is not a finite number >= 0";
        if (beta == 0.0)
            continue;
        if (m.kind[i] < optics::CLOUDS_PHASE_ISOTROPIC || m.kind[i] > optics::CLOUDS_PHASE_HG)
            return lobe + "unknown kind " + std::to_string(m.kind[i]);
        const double param = m.param[i];
        if (!std::isfinite(param) || param < -1.0 || param > 1.0)
            return lobe + "parameter " + formatNumber(param) + " is outside [-1, 1]";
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
        return "camera: fovyDeg = " + formatNumber(fovyDeg) + " is outside (0, 180)";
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
        error = "albedo = " + formatNumber(albedo) + " is outside [0, 1]";
    else if (!std::isfinite(tau) || tau < 0.0 || tau > kMaxSlabTau)
        error = "tau = " + formatNumber(tau) + " is outside [0, " + formatNumber(kMaxSlabTau) + "]";
    else if (!std::isfinite(mu0) || !(mu0 > 0.0) || mu0 > 1.0)
        error = "mu0 = " + formatNumber(mu0) + " is outside (0, 1]";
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
    if (volume.getExtinction().size() != grid.voxelCount() ||
        volume.getAlbedo().size() != grid.voxelCount() ||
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
