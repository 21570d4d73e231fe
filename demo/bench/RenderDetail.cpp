// osgclouds_bench render: what the sub-grid detail adds and what it keeps (issue 16's figures):
// a view 2 km from a cloud's edge, the share of its image power at high frequencies, and the
// coarse columns' optical depth with and without the detail.
#include "RenderShared.h"

#include <osgClouds/reference/ReferenceRenderer>

#include <algorithm>
#include <cmath>
#include <complex>
#include <limits>

namespace bench
{
namespace renderbench
{

View edgeView(const CloudVolume& volume)
{
    // The cloudy cell nearest the grid's centre, at the middle of the occupied layer, with 4 km
    // of clear air south of it: the eye 2 km south of its south face, looking north, level.
    const VolumeGrid& g = volume.getGrid();
    const std::vector<float>& sigma = volume.getExtinction();
    const osg::BoundingBoxd occupied = occupiedBox(volume);
    const osg::Vec3d corner = g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.front());
    View v;
    v.framed = "edge";
    if (!occupied.valid())
        return v;
    const double zMid = 0.5 * (occupied.zMin() + occupied.zMax());
    int k = 0;
    while (k + 1 < g.nz && g.zLevels[std::size_t(k) + 1] - g.zLevels.front() < zMid)
        ++k;
    const int clear = int(std::ceil(4000.0 / g.dy));
    double best = std::numeric_limits<double>::infinity();
    int bi = -1, bj = -1;
    for (int j = clear; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            auto at = [&](int jj)
            { return sigma[(std::size_t(k) * g.ny + std::size_t(jj)) * g.nx + std::size_t(i)]; };
            if (!(at(j) > 0.0f))
                continue;
            bool open = true;
            for (int d = 1; d <= clear && open; ++d)
                open = !(at(j - d) > 0.0f);
            const double di = i - 0.5 * g.nx, dj = j - 0.5 * g.ny;
            if (open && di * di + dj * dj < best)
            {
                best = di * di + dj * dj;
                bi = i;
                bj = j;
            }
        }
    if (bi < 0)
        return v;
    const double z =
        corner.z() + 0.5 * (g.zLevels[std::size_t(k)] + g.zLevels[std::size_t(k) + 1]) - g.zLevels.front();
    v.eye = osg::Vec3d(corner.x() + (bi + 0.5) * g.dx, corner.y() + bj * g.dy - 2000.0, z);
    v.center = v.eye + osg::Vec3d(0.0, 1000.0, 0.0);
    v.fovyDeg = 45.0;
    v.zNear = 10.0;
    v.zFar = 2.0 * (g.bounds()._max - g.bounds()._min).length();
    v.box = occupied;
    return v;
}

double highFrequencyShare(const FloatFrame& f)
{
    // The cloud pixels (alpha > 0.01) less their mean, zero elsewhere; a 2-D DFT (rows, then
    // columns); the power at radial frequencies above 1/16 cycle a pixel (1/8 of Nyquist) over
    // all but the mean's.
    const int w = f.width, h = f.height;
    std::vector<std::complex<double>> a(std::size_t(w) * std::size_t(h));
    double sum = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
        if (f.alpha[i] > 0.01f)
        {
            sum += f.radiance[i];
            ++n;
        }
    if (n == 0)
        return std::numeric_limits<double>::quiet_NaN();
    const double mean = sum / double(n);
    for (std::size_t i = 0; i < a.size(); ++i)
        a[i] = f.alpha[i] > 0.01f ? double(f.radiance[i]) - mean : 0.0;
    auto dft = [](std::vector<std::complex<double>>& line)
    {
        const std::size_t m = line.size();
        std::vector<std::complex<double>> out(m);
        std::vector<std::complex<double>> twiddle(m);
        for (std::size_t k = 0; k < m; ++k)
            twiddle[k] = std::polar(1.0, -2.0 * M_PI * double(k) / double(m));
        for (std::size_t k = 0; k < m; ++k)
        {
            std::complex<double> s = 0.0;
            for (std::size_t x = 0; x < m; ++x)
                s += line[x] * twiddle[(k * x) % m];
            out[k] = s;
        }
        line.swap(out);
    };
    std::vector<std::complex<double>> line;
    for (int y = 0; y < h; ++y)
    {
        line.assign(a.begin() + std::ptrdiff_t(y) * w, a.begin() + std::ptrdiff_t(y + 1) * w);
        dft(line);
        std::copy(line.begin(), line.end(), a.begin() + std::ptrdiff_t(y) * w);
    }
    double high = 0.0, total = 0.0;
    line.resize(std::size_t(h));
    for (int x = 0; x < w; ++x)
    {
        for (int y = 0; y < h; ++y)
            line[std::size_t(y)] = a[std::size_t(y) * std::size_t(w) + std::size_t(x)];
        dft(line);
        const double fx = double(std::min(x, w - x)) / double(w);
        for (int y = 0; y < h; ++y)
        {
            if (x == 0 && y == 0)
                continue;
            const double fy = double(std::min(y, h - y)) / double(h);
            const double power = std::norm(line[std::size_t(y)]);
            total += power;
            if (std::sqrt(fx * fx + fy * fy) > 1.0 / 16.0)
                high += power;
        }
    }
    return total > 0.0 ? high / total : std::numeric_limits<double>::quiet_NaN();
}

double columnTauChange(const CloudVolume& volume, const RenderSettings& detail)
{
    // Every 8th column on both axes (all of a small grid), marched straight down in 512 steps.
    RenderSettings coarse;
    coarse.steps = 512;
    RenderSettings fine = coarse;
    fine.detailStrength = detail.detailStrength;
    fine.detailScale = detail.detailScale;
    // The light does not matter for the transmittance: any light of the grid.
    osg::ref_ptr<LightVolume> light =
        new LightVolume(volume.getGrid(), std::vector<float>(volume.getGrid().voxelCount(), 1.0f),
                        osg::Vec3d(0.0, 0.0, 1.0), LightModel());
    osg::ref_ptr<ReferenceRenderer> a = new ReferenceRenderer(volume, *light, coarse);
    osg::ref_ptr<ReferenceRenderer> b = new ReferenceRenderer(volume, *light, fine);
    if (!a->valid() || !b->valid())
        return std::numeric_limits<double>::quiet_NaN();
    const VolumeGrid& g = volume.getGrid();
    const osg::BoundingBoxd box = g.bounds();
    const int every = g.nx * g.ny > 4096 ? 8 : 1;
    std::vector<double> changes;
    for (int j = 0; j < g.ny; j += every)
        for (int i = 0; i < g.nx; i += every)
        {
            const osg::Vec3d top(box.xMin() + (i + 0.5) * g.dx, box.yMin() + (j + 0.5) * g.dy,
                                 box.zMax() + 1.0);
            const double ta = a->marchRay(top, osg::Vec3d(0, 0, -1)).transmittance;
            const double tb = b->marchRay(top, osg::Vec3d(0, 0, -1)).transmittance;
            const double tauA = -std::log(ta), tauB = -std::log(tb);
            if (tauA > 0.1 && std::isfinite(tauA) && std::isfinite(tauB))
                changes.push_back(std::abs(tauB - tauA) / tauA);
        }
    if (changes.empty())
        return std::numeric_limits<double>::quiet_NaN();
    std::nth_element(changes.begin(), changes.begin() + std::ptrdiff_t(changes.size() / 2), changes.end());
    return changes[changes.size() / 2];
}

} // namespace renderbench
} // namespace bench
