/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The detail noise: <osgClouds/CloudDetail>.
#include <osgClouds/CloudDetail>
#include <osgClouds/Random>

#include <algorithm>
#include <cmath>
#include <cstdint>

namespace osgClouds
{

namespace
{
// A lattice point's hash, periodic over period cells a side, for one octave (salt).
std::uint32_t latticeHash(int x, int y, int z, int period, std::uint32_t salt)
{
    auto wrap = [period](int v) { return std::uint32_t(((v % period) + period) % period); };
    return hash32(wrap(x) + hash32(wrap(y) + hash32(wrap(z) + hash32(salt + 0x9e3779b9u))));
}

double unitFloat(std::uint32_t h)
{
    return double(h >> 8) * (1.0 / 16777216.0);
}

// Gradient noise (Perlin 2002's quintic fade, gradients from 12 cube-edge directions), period
// cells over the unit tile, in about [-1, 1].
double gradientNoise(const osg::Vec3d& u, int period, std::uint32_t salt)
{
    static const double g[12][3] = {{1, 1, 0}, {-1, 1, 0}, {1, -1, 0}, {-1, -1, 0},
                                    {1, 0, 1}, {-1, 0, 1}, {1, 0, -1}, {-1, 0, -1},
                                    {0, 1, 1}, {0, -1, 1}, {0, 1, -1}, {0, -1, -1}};
    const osg::Vec3d p = u * double(period);
    const int ix = int(std::floor(p.x())), iy = int(std::floor(p.y())), iz = int(std::floor(p.z()));
    const double fx = p.x() - ix, fy = p.y() - iy, fz = p.z() - iz;
    auto fade = [](double t) { return t * t * t * (t * (t * 6.0 - 15.0) + 10.0); };
    double corner[8];
    for (int c = 0; c < 8; ++c)
    {
        const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
        const double* gr = g[latticeHash(ix + dx, iy + dy, iz + dz, period, salt) % 12u];
        corner[c] = gr[0] * (fx - dx) + gr[1] * (fy - dy) + gr[2] * (fz - dz);
    }
    const double wx = fade(fx), wy = fade(fy), wz = fade(fz);
    auto lerp = [](double a, double b, double t) { return a + (b - a) * t; };
    const double x00 = lerp(corner[0], corner[1], wx), x10 = lerp(corner[2], corner[3], wx);
    const double x01 = lerp(corner[4], corner[5], wx), x11 = lerp(corner[6], corner[7], wx);
    return lerp(lerp(x00, x10, wy), lerp(x01, x11, wy), wz);
}

// Worley noise: the distance to the nearest of one feature point per cell (cells a side over the
// tile), in cell units, clamped to [0, 1].
double worleyNoise(const osg::Vec3d& u, int cells, std::uint32_t salt)
{
    const osg::Vec3d p = u * double(cells);
    const int ix = int(std::floor(p.x())), iy = int(std::floor(p.y())), iz = int(std::floor(p.z()));
    double best = 1e9;
    for (int dz = -1; dz <= 1; ++dz)
        for (int dy = -1; dy <= 1; ++dy)
            for (int dx = -1; dx <= 1; ++dx)
            {
                const int cx = ix + dx, cy = iy + dy, cz = iz + dz;
                const std::uint32_t h = latticeHash(cx, cy, cz, cells, salt);
                const osg::Vec3d feature(cx + unitFloat(h), cy + unitFloat(hash32(h)),
                                         cz + unitFloat(hash32(h + 1u)));
                best = std::min(best, (feature - p).length2());
            }
    return std::min(1.0, std::sqrt(best));
}
} // namespace

DetailNoise::DetailNoise()
{
    const int n = kSize;
    std::vector<double> v(std::size_t(n) * n * n);
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i)
            {
                const osg::Vec3d u((i + 0.5) / n, (j + 0.5) / n, (k + 0.5) / n);
                // Gradient fBm in [0, 1] and inverted Worley fBm in [0, 1].
                const double perlin = std::clamp(0.5 + 0.5 *
                                                           (0.5333 * gradientNoise(u, 4, 1u) +
                                                            0.2667 * gradientNoise(u, 8, 2u) +
                                                            0.1333 * gradientNoise(u, 16, 3u)) *
                                                           1.4,
                                                 0.0, 1.0);
                const double worley = 1.0 - (0.625 * worleyNoise(u, 4, 4u) + 0.25 * worleyNoise(u, 8, 5u) +
                                             0.125 * worleyNoise(u, 16, 6u));
                // Perlin-Worley: the gradient noise remapped from [worley - 1, 1] to [0, 1].
                const double value = std::clamp((perlin - (worley - 1.0)) / (2.0 - worley), 0.0, 1.0);
                v[(std::size_t(k) * n + std::size_t(j)) * n + std::size_t(i)] = value;
            }
    // Equalised: each value replaced by its rank's centre, (rank + 1/2) / count (ties by index),
    // so the noise is uniform on (0, 1), mean 1/2 to rounding, whatever the raw contrast.
    std::vector<std::uint32_t> order(v.size());
    for (std::size_t c = 0; c < v.size(); ++c)
        order[c] = std::uint32_t(c);
    std::sort(order.begin(), order.end(),
              [&v](std::uint32_t a, std::uint32_t b) { return v[a] < v[b] || (v[a] == v[b] && a < b); });
    _values.resize(v.size());
    for (std::size_t r = 0; r < order.size(); ++r)
        _values[order[r]] = float((double(r) + 0.5) / double(order.size()));
}

double DetailNoise::sample(const osg::Vec3d& u) const
{
    const int n = kSize;
    double f[3];
    int i0[3];
    for (int a = 0; a < 3; ++a)
    {
        const double x = u[a] * n - 0.5;
        const double fl = std::floor(x);
        f[a] = x - fl;
        i0[a] = int(((long long)(fl) % n + n) % n);
    }
    double result = 0.0;
    for (int c = 0; c < 8; ++c)
    {
        const int dx = c & 1, dy = (c >> 1) & 1, dz = (c >> 2) & 1;
        const int x = (i0[0] + dx) % n, y = (i0[1] + dy) % n, z = (i0[2] + dz) % n;
        const double w = (dx ? f[0] : 1.0 - f[0]) * (dy ? f[1] : 1.0 - f[1]) * (dz ? f[2] : 1.0 - f[2]);
        result += w * double(_values[(std::size_t(z) * n + std::size_t(y)) * n + std::size_t(x)]);
    }
    return result;
}

const DetailNoise& DetailNoise::instance()
{
    static const DetailNoise noise;
    return noise;
}

} // namespace osgClouds
