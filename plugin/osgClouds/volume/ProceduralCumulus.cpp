/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/Optics>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/Random>

#include "common/WorkerPool.h"

#include <osg/Notify>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <locale>
#include <new>
#include <sstream>
#include <system_error>
#include <thread>
#include <vector>

#define LC "[osgClouds::ProceduralCumulus] "

// The field is a pure function of the parameters. It uses integer hashing and the IEEE basic
// operations (+ - * / floor, all correctly rounded), never libm's transcendental functions,
// random-number distributions or rand(), whose results differ between platforms; every voxel is
// computed on its own, so the thread count cannot change a bit of it. A compiler that fuses
// a * b + c into an FMA (GCC's C++ default wherever FMA exists: aarch64, -march=haswell) may move
// the last bit of a double; that survives the rounding to float only by a rare chance. Measured:
// GCC 12 and Clang with -march=haswell give the same bytes for the default field as plain x86-64.
// The GoldenChecksum test would catch a build that differs; -ffp-contract=off then fixes it.

namespace osgClouds
{
namespace
{
const int kMaxCellsPerAxis = 4096;
const std::uint64_t kMaxCells = std::uint64_t(1) << 28;
const unsigned kThreads = 2;

std::string text(double v)
{
    std::ostringstream out;
    out.imbue(std::locale::classic());
    out.precision(12);
    out << v;
    return out.str();
}

// ---------------------------------------------------------------------------------------------
// Hash and noise.

// Hash of a lattice point. The coordinates enter through their low 32 bits, so the noise
// repeats every 2^32 lattice cells, far beyond any grid.
inline std::uint32_t hashLattice(std::uint32_t seed, std::int64_t x, std::int64_t y, std::int64_t z)
{
    std::uint32_t h = hash32(seed ^ std::uint32_t(x) * 0x9e3779b1U);
    h = hash32(h ^ std::uint32_t(y) * 0x85ebca77U);
    return hash32(h ^ std::uint32_t(z) * 0xc2b2ae3dU);
}

// The seed of one octave of one noise stream.
inline std::uint32_t streamSeed(std::uint32_t seed, std::uint32_t stream, int octave)
{
    return hash32(seed ^ hash32(stream * 0x9e3779b9U + std::uint32_t(octave) * 0x632be5abU + 1U));
}

// floor(v) as an integer and the fraction v - floor(v). The clamp keeps the conversion defined
// for absurd coordinates, where the fraction has no precision left anyway.
inline std::int64_t latticeFloor(double v, double& fraction)
{
    const double f = std::floor(v);
    fraction = v - f;
    const double limit = 4611686018427387904.0; // 2^62
    return std::int64_t(std::min(std::max(f, -limit), limit));
}

// Quintic fade 6t^5 - 15t^4 + 10t^3: zero first and second derivatives at the lattice, so the
// fBm has no creases there (the cubic fade leaves visible grid lines in thresholded noise).
inline double fade(double t)
{
    return t * t * t * (t * (t * 6.0 - 15.0) + 10.0);
}

inline double lerp(double a, double b, double t)
{
    return a + (b - a) * t;
}

inline double clamp01(double v)
{
    return std::min(std::max(v, 0.0), 1.0);
}

inline double smoothstep(double e0, double e1, double v)
{
    const double t = clamp01((v - e0) / (e1 - e0));
    return t * t * (3.0 - 2.0 * t);
}

struct Grad2
{
    double x, y;
};

// Eight directions around the circle.
const Grad2 kGrad2[8] = {{1.0, 0.0},
                         {-1.0, 0.0},
                         {0.0, 1.0},
                         {0.0, -1.0},
                         {0.70710678118654752, 0.70710678118654752},
                         {-0.70710678118654752, 0.70710678118654752},
                         {0.70710678118654752, -0.70710678118654752},
                         {-0.70710678118654752, -0.70710678118654752}};

struct Grad3
{
    double x, y, z;
};

// The twelve cube-edge directions padded to sixteen (Perlin 2002), so that four hash bits pick one.
const Grad3 kGrad3[16] = {{1, 1, 0},  {-1, 1, 0},  {1, -1, 0}, {-1, -1, 0}, {1, 0, 1},  {-1, 0, 1},
                          {1, 0, -1}, {-1, 0, -1}, {0, 1, 1},  {0, -1, 1},  {0, 1, -1}, {0, -1, -1},
                          {1, 1, 0},  {-1, 1, 0},  {0, -1, 1}, {0, -1, -1}};

// Gradient noise in 2-D, roughly in [-0.7, 0.7].
double noise2(double x, double y, std::uint32_t seed)
{
    double fx, fy;
    const std::int64_t ix = latticeFloor(x, fx);
    const std::int64_t iy = latticeFloor(y, fy);
    auto corner = [&](std::int64_t dx, std::int64_t dy)
    {
        const Grad2& g = kGrad2[hashLattice(seed, ix + dx, iy + dy, 0) >> 29];
        return g.x * (fx - double(dx)) + g.y * (fy - double(dy));
    };
    const double u = fade(fx);
    const double v = fade(fy);
    return lerp(lerp(corner(0, 0), corner(1, 0), u), lerp(corner(0, 1), corner(1, 1), u), v);
}

// Gradient noise in 3-D, roughly in [-1, 1].
double noise3(double x, double y, double z, std::uint32_t seed)
{
    double fx, fy, fz;
    const std::int64_t ix = latticeFloor(x, fx);
    const std::int64_t iy = latticeFloor(y, fy);
    const std::int64_t iz = latticeFloor(z, fz);
    auto corner = [&](std::int64_t dx, std::int64_t dy, std::int64_t dz)
    {
        const Grad3& g = kGrad3[hashLattice(seed, ix + dx, iy + dy, iz + dz) >> 28];
        return g.x * (fx - double(dx)) + g.y * (fy - double(dy)) + g.z * (fz - double(dz));
    };
    const double u = fade(fx);
    const double v = fade(fy);
    const double w = fade(fz);
    const double z0 =
        lerp(lerp(corner(0, 0, 0), corner(1, 0, 0), u), lerp(corner(0, 1, 0), corner(1, 1, 0), u), v);
    const double z1 =
        lerp(lerp(corner(0, 0, 1), corner(1, 0, 1), u), lerp(corner(0, 1, 1), corner(1, 1, 1), u), v);
    return lerp(z0, z1, w);
}

// Fractional Brownian motion: octaves of halving wavelength and amplitude, normalised by the
// total amplitude. Each octave has its own seed, so the lattices of the octaves (which coincide
// at the origin when the frequency doubles) carry unrelated gradients.
struct Fbm
{
    double wavelength = 1.0; // metres, of the first octave
    int octaves = 1;
    std::uint32_t seed = 0;
    std::uint32_t stream = 0;

    double operator()(double x, double y) const
    {
        double sum = 0.0, amplitude = 1.0, total = 0.0, frequency = 1.0 / wavelength;
        for (int o = 0; o < octaves; ++o)
        {
            sum += amplitude * noise2(x * frequency, y * frequency, streamSeed(seed, stream, o));
            total += amplitude;
            amplitude *= 0.5;
            frequency *= 2.0;
        }
        return sum / total;
    }

    double operator()(double x, double y, double z) const
    {
        double sum = 0.0, amplitude = 1.0, total = 0.0, frequency = 1.0 / wavelength;
        for (int o = 0; o < octaves; ++o)
        {
            sum +=
                amplitude * noise3(x * frequency, y * frequency, z * frequency, streamSeed(seed, stream, o));
            total += amplitude;
            amplitude *= 0.5;
            frequency *= 2.0;
        }
        return sum / total;
    }
};

// Octaves from wavelength down to no shorter than shortest, at least one, at most maxOctaves.
int octaveCount(double wavelength, double shortest, int maxOctaves)
{
    int octaves = 1;
    while (octaves < maxOctaves && wavelength * 0.5 >= shortest)
    {
        wavelength *= 0.5;
        ++octaves;
    }
    return octaves;
}

// ---------------------------------------------------------------------------------------------
// The cloud model.

struct Model
{
    VolumeGrid grid;
    double base = 0.0;         // cloud base, metres
    double depth = 0.0;        // cloudTop - cloudBase
    double minThickness = 0.0; // thickness of the thinnest cloud, at a footprint's edge
    double bottomRamp = 0.0;   // height over which density rises above the base
    Fbm detail;                // 3-D erosion noise

    // Top of a column of cloudiness c in (0, 1]. The ease-out c (2 - c) lifts towers quickly off
    // the footprint's edge and flattens them into a dome near the peak of the coverage map.
    double top(double c) const { return base + minThickness + (depth - minThickness) * c * (2.0 - c); }

    // Density in [0, 1] at (x, y, z) in a column of cloudiness c (0 is clear sky).
    double density(double c, double x, double y, double z) const
    {
        if (!(c > 0.0) || !(z > base) || !(z < top(c)))
            return 0.0;
        const double n = clamp01(0.5 + 0.8 * detail(x, y, z));
        // Erosion scales the cloudiness, never shifts it: cc stays > 0 wherever c > 0, and every
        // column with c > 0 keeps cloud up to base + minThickness whatever the noise (top(cc) is
        // at least that), so the footprint, and with it the coverage, is exactly the thresholded
        // map. Above that the eroded top surface top(cc) varies in 3-D: billows on the sides and
        // the top.
        const double cc = c * (1.0 - 0.6 * n);
        const double ztop = top(cc);
        if (!(z < ztop))
            return 0.0;
        const double bottom = smoothstep(0.0, bottomRamp, z - base);
        const double rounded = smoothstep(0.0, 0.3 * (ztop - base), ztop - z);
        const double edge = smoothstep(0.0, 0.25, cc);
        const double interior = 1.0 - 0.35 * n;
        return clamp01(bottom * rounded * edge * interior);
    }
};
} // namespace

std::string ProceduralCumulusParams::validate() const
{
    const char* const P = "ProceduralCumulusParams: ";
    const int dims[3] = {nx, ny, nz};
    const char* dimNames[3] = {"nx", "ny", "nz"};
    for (int a = 0; a < 3; ++a)
        if (dims[a] < 1 || dims[a] > kMaxCellsPerAxis)
            return std::string(P) + dimNames[a] + " = " + std::to_string(dims[a]) + " is not in [1, " +
                   std::to_string(kMaxCellsPerAxis) + "]";
    const std::uint64_t cells = std::uint64_t(nx) * std::uint64_t(ny) * std::uint64_t(nz);
    if (cells > kMaxCells)
        return std::string(P) + std::to_string(nx) + " x " + std::to_string(ny) + " x " + std::to_string(nz) +
               " = " + std::to_string(cells) + " cells exceeds the limit of " + std::to_string(kMaxCells);

    const double sizes[3] = {sizeX, sizeY, height};
    const char* sizeNames[3] = {"sizeX", "sizeY", "height"};
    for (int a = 0; a < 3; ++a)
    {
        if (!(std::isfinite(sizes[a]) && sizes[a] > 0.0))
            return std::string(P) + sizeNames[a] + " = " + text(sizes[a]) + " m is not finite and > 0";
        const double spacing = sizes[a] / double(dims[a]);
        if (!(spacing >= VolumeGrid::kMinSpacing && spacing <= VolumeGrid::kMaxSpacing))
            return std::string(P) + sizeNames[a] + " / " + dimNames[a] + " = " + text(spacing) +
                   " m (the cell size) is not in [" + text(VolumeGrid::kMinSpacing) + ", " +
                   text(VolumeGrid::kMaxSpacing) + "] m";
    }
    if (!(std::isfinite(cloudBase) && cloudBase >= 0.0))
        return std::string(P) + "cloudBase = " + text(cloudBase) + " m is not finite and >= 0";
    if (!(std::isfinite(cloudTop) && cloudTop > cloudBase))
        return std::string(P) + "cloudTop = " + text(cloudTop) +
               " m is not above cloudBase = " + text(cloudBase) + " m";
    if (!(cloudTop <= height))
        return std::string(P) + "cloudTop = " + text(cloudTop) + " m is above height = " + text(height) +
               " m";
    if (!(coverage >= 0.0 && coverage <= 1.0))
        return std::string(P) + "coverage = " + text(coverage) + " is not in [0, 1]";
    if (!(peakExtinction >= 0.0 && peakExtinction <= 10.0))
        return std::string(P) + "peakExtinction = " + text(peakExtinction) + " 1/m is not in [0, 10] 1/m";
    if (!(albedo >= 0.0 && albedo <= 1.0))
        return std::string(P) + "albedo = " + text(albedo) + " is not in [0, 1]";
    if (!(std::abs(g) <= 1.0))
        return std::string(P) + "g = " + text(g) + " is not in [-1, 1]";
    if (!(smallParticleShare >= 0.0 && smallParticleShare <= 1.0))
        return std::string(P) + "smallParticleShare = " + text(smallParticleShare) + " is not in [0, 1]";
    return std::string();
}

namespace
{
osg::ref_ptr<CloudVolume> generate(const ProceduralCumulusParams& params, std::string& error)
{
    const int nx = params.nx, ny = params.ny, nz = params.nz;
    const std::size_t columns = std::size_t(nx) * std::size_t(ny);

    CloudVolume::Fields fields;
    VolumeGrid& grid = fields.grid;
    grid.nx = nx;
    grid.ny = ny;
    grid.nz = nz;
    grid.dx = params.sizeX / double(nx);
    grid.dy = params.sizeY / double(ny);
    grid.origin = osg::Vec3d(-0.5 * params.sizeX, -0.5 * params.sizeY, 0.0);
    grid.zLevels.resize(std::size_t(nz) + 1);
    // height * k / nz rather than k * (height / nz): the top level is exactly height.
    for (int k = 0; k <= nz; ++k)
        grid.zLevels[std::size_t(k)] = params.height * double(k) / double(nz);

    Model model;
    model.base = params.cloudBase;
    model.depth = params.cloudTop - params.cloudBase;
    const double dz = params.height / double(nz);
    const double cell = std::max(grid.dx, grid.dy);
    // The thinnest cloud spans more than one level, so every cloudy column holds a level centre
    // inside it (the coverage guarantee depends on that), unless the layer itself is thinner.
    model.minThickness = std::min(model.depth, std::max(1.5 * dz, 0.1 * model.depth));
    model.bottomRamp = 0.5 * model.minThickness;

    // Horizontal scale: cumulus are about as wide as they are deep and cluster on a few times
    // that; the grid must resolve a feature by about four cells. Octaves stop at two cells.
    const double wavelength = std::max(3.0 * model.depth, 4.0 * cell);
    Fbm coverageMap;
    coverageMap.wavelength = wavelength;
    coverageMap.octaves = octaveCount(wavelength, 2.0 * cell, 6);
    coverageMap.seed = params.seed;
    coverageMap.stream = 1;
    model.detail.wavelength = std::max(wavelength / 5.0, 3.0 * cell);
    model.detail.octaves = octaveCount(model.detail.wavelength, 1.5 * cell, 3);
    model.detail.seed = params.seed;
    model.detail.stream = 2;

    // The 2-D map at the column centres.
    std::vector<double> map(columns);
    auto mapRow = [&](int j)
    {
        const double y = grid.origin.y() + (double(j) + 0.5) * grid.dy;
        for (int i = 0; i < nx; ++i)
            map[std::size_t(j) * nx + i] = coverageMap(grid.origin.x() + (double(i) + 0.5) * grid.dx, y);
    };
    parallelFor(int(kThreads), ny, mapRow);

    // Threshold at the (1 - coverage) quantile: the nCloudy columns with the largest values are
    // cloudy, the rest clear. The quantile is an order statistic, so it is the same whatever the
    // selection algorithm does with equal keys.
    const std::size_t nCloudy = std::min(columns, std::size_t(params.coverage * double(columns) + 0.5));
    const double mapMin = *std::min_element(map.begin(), map.end());
    const double mapMax = *std::max_element(map.begin(), map.end());
    double threshold = 0.0;
    if (nCloudy == 0)
        threshold = mapMax;
    else if (nCloudy == columns)
        threshold = mapMin - std::max(1e-3 * (mapMax - mapMin), 1e-12);
    else
    {
        std::vector<double> sorted(map);
        const std::size_t rank = columns - nCloudy - 1;
        std::nth_element(sorted.begin(), sorted.begin() + std::ptrdiff_t(rank), sorted.end());
        threshold = sorted[rank];
    }
    // Cloudiness: the excess over the threshold, 1 at three quarters of the largest excess, so
    // that the few highest peaks of the map all reach cloudTop rather than a single one.
    const double excessRef = std::max(0.75 * (mapMax - threshold), 1e-300);
    for (double& m : map)
        m = m > threshold ? std::min(1.0, (m - threshold) / excessRef) : 0.0;

    const std::size_t n = columns * std::size_t(nz);
    fields.extinction.assign(n, 0.0f);
    fields.albedo.assign(1, float(params.albedo));
    fields.lobes = PhaseLobes::rayleighSchlick(optics::schlickKFromG(params.g));
    fields.phaseWeights.assign(2 * n, 0.0f);

    const double peak = params.peakExtinction;
    const double share = params.smallParticleShare;
    auto levelSlab = [&](int k)
    {
        const double z = 0.5 * (grid.zLevels[std::size_t(k)] + grid.zLevels[std::size_t(k) + 1]);
        // Droplets grow with height above the base, so the small-particle share s falls through
        // the cloud layer, by +-s (1 - s) / 4 about s: in [0, 1] for any s, and the pure cases
        // s = 0 and s = 1 stay pure.
        const double u = clamp01((z - model.base) / model.depth);
        const float rayleigh = float(clamp01(share + 0.5 * share * (1.0 - share) * (0.5 - u)));
        const float schlick = float(1.0 - double(rayleigh));
        for (int j = 0; j < ny; ++j)
        {
            const double y = grid.origin.y() + (double(j) + 0.5) * grid.dy;
            for (int i = 0; i < nx; ++i)
            {
                const std::size_t index = grid.index(i, j, k);
                fields.phaseWeights[2 * index] = rayleigh;
                fields.phaseWeights[2 * index + 1] = schlick;
                const double c = map[std::size_t(j) * nx + i];
                if (c > 0.0)
                {
                    const double x = grid.origin.x() + (double(i) + 0.5) * grid.dx;
                    fields.extinction[index] = float(peak * model.density(c, x, y, z));
                }
            }
        }
    };
    parallelFor(int(kThreads), nz, levelSlab);

    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(fields), CloudVolume::REJECT, report);
    if (!volume)
        error = "ProceduralCumulus: the generated field was rejected: " + report.error;
    return volume;
}
} // namespace

osg::ref_ptr<CloudVolume> makeProceduralCumulus(const ProceduralCumulusParams& params, std::string* error)
{
    std::string message = params.validate();
    if (message.empty())
        message = checkVolumeBudget("ProceduralCumulus", std::uint64_t(params.nx), std::uint64_t(params.ny),
                                    std::uint64_t(params.nz), ProceduralCumulusParams::kBytesPerCell,
                                    params.memoryBudget ? params.memoryBudget : defaultVolumeBudget());
    osg::ref_ptr<CloudVolume> volume;
    if (message.empty())
    {
        try
        {
            const auto start = std::chrono::steady_clock::now();
            volume = generate(params, message);
            const double ms =
                std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
            if (volume)
            {
                OSG_INFO << LC << "generated " << params.nx << " x " << params.ny << " x " << params.nz
                         << " (seed " << params.seed << ") in " << ms << " ms" << std::endl;
            }
        }
        catch (const std::bad_alloc&)
        {
            volume = nullptr;
            message = "ProceduralCumulus: out of memory for " + std::to_string(params.nx) + " x " +
                      std::to_string(params.ny) + " x " + std::to_string(params.nz) + " cells";
        }
    }
    if (!volume)
    {
        OSG_WARN << LC << message << std::endl;
    }
    if (error)
        *error = volume ? std::string() : message;
    return volume;
}

} // namespace osgClouds
