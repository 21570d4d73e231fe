/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/GridSampling>

#include <algorithm>
#include <cmath>
#include <limits>

namespace osgClouds
{

GridSampler::GridSampler(const VolumeGrid& grid) : _grid(grid)
{
    for (int k = 0; k < grid.nz; ++k)
        _zCentres.push_back(grid.origin.z() + 0.5 * (grid.zLevels[k] + grid.zLevels[k + 1]));
}

osg::Vec3d GridSampler::fractionalIndex(const osg::Vec3d& p) const
{
    double fx = (p.x() - _grid.origin.x()) / _grid.dx - 0.5;
    double fy = (p.y() - _grid.origin.y()) / _grid.dy - 0.5;
    double fz = 0.0;
    if (_zCentres.size() > 1)
    {
        auto it = std::upper_bound(_zCentres.begin(), _zCentres.end(), p.z());
        if (it == _zCentres.begin())
            fz = 0.0;
        else if (it == _zCentres.end())
            fz = double(_zCentres.size() - 1);
        else
        {
            std::size_t k = std::size_t(it - _zCentres.begin()) - 1;
            fz = k + (p.z() - _zCentres[k]) / (_zCentres[k + 1] - _zCentres[k]);
        }
    }
    return osg::Vec3d(std::clamp(fx, 0.0, double(std::max(0, _grid.nx - 1))),
                      std::clamp(fy, 0.0, double(std::max(0, _grid.ny - 1))), fz);
}

float GridSampler::sample(const float* field, const osg::Vec3d& p, int stride, int offset) const
{
    if (_grid.voxelCount() == 0)
        return 0.0f;
    osg::Vec3d f = fractionalIndex(p);
    int i0 = int(f.x()), j0 = int(f.y()), k0 = int(f.z());
    int i1 = std::min(i0 + 1, _grid.nx - 1), j1 = std::min(j0 + 1, _grid.ny - 1),
        k1 = std::min(k0 + 1, _grid.nz - 1);
    float tx = float(f.x() - i0), ty = float(f.y() - j0), tz = float(f.z() - k0);
    auto at = [&](int i, int j, int k) { return field[_grid.index(i, j, k) * stride + offset]; };
    auto lerp = [](float a, float b, float t) { return a + t * (b - a); };
    float c00 = lerp(at(i0, j0, k0), at(i1, j0, k0), tx), c10 = lerp(at(i0, j1, k0), at(i1, j1, k0), tx);
    float c01 = lerp(at(i0, j0, k1), at(i1, j0, k1), tx), c11 = lerp(at(i0, j1, k1), at(i1, j1, k1), tx);
    return lerp(lerp(c00, c10, ty), lerp(c01, c11, ty), tz);
}

osg::BoundingBoxd occupiedBox(const CloudVolume& volume)
{
    const VolumeGrid& g = volume.getGrid();
    int lo[3] = {g.nx, g.ny, g.nz}, hi[3] = {-1, -1, -1};
    const float* sigma = volume.getExtinction().data();
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
                if (sigma[g.index(i, j, k)] > 0.0f)
                {
                    const int c[3] = {i, j, k};
                    for (int a = 0; a < 3; ++a)
                    {
                        lo[a] = std::min(lo[a], c[a]);
                        hi[a] = std::max(hi[a], c[a]);
                    }
                }
    osg::BoundingBoxd box;
    if (hi[0] < 0)
        return box;
    const int n[3] = {g.nx, g.ny, g.nz};
    for (int a = 0; a < 3; ++a)
    {
        lo[a] = std::max(0, lo[a] - 1);
        hi[a] = std::min(n[a], hi[a] + 2); // the far face of cell hi + 1
    }
    box._min = osg::Vec3d(lo[0] * g.dx, lo[1] * g.dy, g.zLevels[lo[2]] - g.zLevels.front());
    box._max = osg::Vec3d(hi[0] * g.dx, hi[1] * g.dy, g.zLevels[hi[2]] - g.zLevels.front());
    return box;
}

EmptySpaceGrid EmptySpaceGrid::build(const CloudVolume& volume, int block)
{
    EmptySpaceGrid e;
    const VolumeGrid& g = volume.getGrid();
    e.block = std::clamp(block, 1, 64);
    if (g.voxelCount() == 0)
        return e;
    const int b = e.block;
    e.nx = (g.nx + b - 1) / b;
    e.ny = (g.ny + b - 1) / b;
    e.nz = (g.nz + b - 1) / b;
    e.sizeX = b * g.dx;
    e.sizeY = b * g.dy;
    for (int k = 0; k <= e.nz; ++k)
        e.zBounds.push_back(g.zLevels[std::min(k * b, g.nz)] - g.zLevels.front());
    e.maxExtinction.assign(std::size_t(e.nx) * e.ny * e.nz, 0.0f);

    // Separable dilated maximum: along x over [i b - 1, (i + 1) b], then y, then z.
    const float* sigma = volume.getExtinction().data();
    auto range = [b](int m, int n, int& lo, int& hi)
    {
        lo = std::max(0, m * b - 1);
        hi = std::min(n - 1, (m + 1) * b);
    };
    std::vector<float> alongX(std::size_t(e.nx) * g.ny * g.nz, 0.0f);
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int m = 0; m < e.nx; ++m)
            {
                int lo, hi;
                range(m, g.nx, lo, hi);
                float v = 0.0f;
                for (int i = lo; i <= hi; ++i)
                    v = std::max(v, sigma[g.index(i, j, k)]);
                alongX[(std::size_t(k) * g.ny + j) * e.nx + m] = v;
            }
    std::vector<float> alongY(std::size_t(e.nx) * e.ny * g.nz, 0.0f);
    for (int k = 0; k < g.nz; ++k)
        for (int m = 0; m < e.ny; ++m)
        {
            int lo, hi;
            range(m, g.ny, lo, hi);
            for (int i = 0; i < e.nx; ++i)
            {
                float v = 0.0f;
                for (int j = lo; j <= hi; ++j)
                    v = std::max(v, alongX[(std::size_t(k) * g.ny + j) * e.nx + i]);
                alongY[(std::size_t(k) * e.ny + m) * e.nx + i] = v;
            }
        }
    for (int m = 0; m < e.nz; ++m)
    {
        int lo, hi;
        range(m, g.nz, lo, hi);
        for (int j = 0; j < e.ny; ++j)
            for (int i = 0; i < e.nx; ++i)
            {
                float v = 0.0f;
                for (int k = lo; k <= hi; ++k)
                    v = std::max(v, alongY[(std::size_t(k) * e.ny + j) * e.nx + i]);
                e.maxExtinction[e.index(i, j, m)] = v;
            }
    }
    return e;
}

void EmptySpaceGrid::cellOf(const osg::Vec3d& p, int& i, int& j, int& k) const
{
    i = std::clamp(int(std::floor(p.x() / sizeX)), 0, nx - 1);
    j = std::clamp(int(std::floor(p.y() / sizeY)), 0, ny - 1);
    const auto it = std::upper_bound(zBounds.begin(), zBounds.end(), p.z());
    k = std::clamp(int(it - zBounds.begin()) - 1, 0, nz - 1);
}

double EmptySpaceGrid::exitDistance(const osg::Vec3d& origin, const osg::Vec3d& dir, int i, int j,
                                    int k) const
{
    const double lo[3] = {i * sizeX, j * sizeY, zBounds[k]};
    const double hi[3] = {(i + 1) * sizeX, (j + 1) * sizeY, zBounds[k + 1]};
    double t = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a)
    {
        if (dir[a] > 0.0)
            t = std::min(t, (hi[a] - origin[a]) / dir[a]);
        else if (dir[a] < 0.0)
            t = std::min(t, (lo[a] - origin[a]) / dir[a]);
    }
    return t;
}

double EmptySpaceGrid::emptyShare() const
{
    if (maxExtinction.empty())
        return 0.0;
    return double(std::count(maxExtinction.begin(), maxExtinction.end(), 0.0f)) /
           double(maxExtinction.size());
}

} // namespace osgClouds
