/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include "lighting/LightInputs.h"

#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>

#include <algorithm>

namespace osgClouds
{

// The light grid of density grid g at downsample f: blocks of f x f x f cells (a partial last
// block counts), the levels every f-th of g's.
VolumeGrid lightGrid(const VolumeGrid& g, int f)
{
    if (f == 1)
        return g;
    VolumeGrid c;
    c.nx = (g.nx + f - 1) / f;
    c.ny = (g.ny + f - 1) / f;
    c.nz = (g.nz + f - 1) / f;
    c.origin = g.origin;
    c.dx = g.dx * g.nx / c.nx;
    c.dy = g.dy * g.ny / c.ny;
    c.zLevels.clear();
    for (int k = 0; k < c.nz; ++k)
        c.zLevels.push_back(g.zLevels[std::size_t(k) * f]);
    c.zLevels.push_back(g.zLevels[g.nz]);
    return c;
}

VolumeGrid photonGrid(const VolumeGrid& g, int f)
{
    VolumeGrid c = lightGrid(g, f);
    if (f == 1 || !g.isUniformZ() || g.nz % f == 0)
        return c;
    // A partial last block would make the levels non-uniform, and the view pass would then walk
    // the levels of every grid (CLOUDS_NONUNIFORM_Z): uniform levels over the same height instead.
    const double lo = g.zLevels.front(), hi = g.zLevels.back();
    for (int k = 0; k <= c.nz; ++k)
        c.zLevels[std::size_t(k)] = k == c.nz ? hi : lo + (hi - lo) * double(k) / double(c.nz);
    return c;
}

// Averages over blocks of downsample^3 cells: extinction by volume, albedo by extinction,
// lobe weights by scattering (so the block scatters what its cells scatter).
void growInSlabs(std::vector<float>& v, std::size_t n, float value, LightPacer* pacer)
{
    const std::size_t slab = std::size_t(1) << 18;
    v.clear();
    v.reserve(n);
    while (v.size() < n)
    {
        if (pacer)
            pacer->beforeSlab();
        v.resize(std::min(n, v.size() + slab), value);
    }
}

void prepareInputs(const CloudVolume& volume, int f, LightInputs& in, bool uniformLevels, LightPacer* pacer)
{
    const VolumeGrid& g = volume.getGrid();
    const PhaseLobes& lobes = volume.getLobes();
    in.lobes = lobes.count > 0 ? lobes.count : 1;
    if (lobes.count > 0)
    {
        in.kind = lobes.kind;
        in.param = lobes.param;
    }
    const bool hasWeights = lobes.count > 0 && !volume.getPhaseWeights().empty();
    if (f == 1)
    {
        in.grid = g;
        in.sigma = volume.getExtinction().data();
        in.albedo = volume.getAlbedo().data();
        in.weights = hasWeights ? volume.getPhaseWeights().data() : nullptr;
        return;
    }
    in.grid = uniformLevels ? photonGrid(g, f) : lightGrid(g, f);
    const VolumeGrid& c = in.grid;
    // Each fine level goes to the coarse level holding its centre (for lightGrid's levels, every
    // f-th of the fine ones, that is level k / f).
    std::vector<int> coarseLevel(std::size_t(g.nz));
    for (int k = 0; k < g.nz; ++k)
    {
        const double zc = 0.5 * (g.zLevels[std::size_t(k)] + g.zLevels[std::size_t(k) + 1]);
        const int ck = int(std::upper_bound(c.zLevels.begin(), c.zLevels.end(), zc) - c.zLevels.begin()) - 1;
        coarseLevel[std::size_t(k)] = std::clamp(ck, 0, c.nz - 1);
    }

    const std::size_t n = c.voxelCount();
    std::vector<double> vol(n, 0.0), ext(n, 0.0), sca(n, 0.0), w(n * in.lobes, 0.0),
        wPlain(n * in.lobes, 0.0);
    const float* sigma = volume.getExtinction().data();
    const float* albedo = volume.getAlbedo().data();
    const float* weights = volume.getPhaseWeights().data();
    for (int k = 0; k < g.nz; ++k)
    {
        // A level at a time under a pacer (LightingEngine's frame budget): the whole grid at once
        // took 100+ ms beside the frames of a software GL.
        if (pacer)
            pacer->beforeSlab();
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                int ci = std::min(c.nx - 1, int((i + 0.5) * c.nx / g.nx));
                int cj = std::min(c.ny - 1, int((j + 0.5) * c.ny / g.ny));
                std::size_t cell = c.index(ci, cj, coarseLevel[std::size_t(k)]), fine = g.index(i, j, k);
                double v = g.dz(k);
                double s = double(sigma[fine]) * v, a = s * double(albedo[fine]);
                vol[cell] += v;
                ext[cell] += s;
                sca[cell] += a;
                double sum = 0.0;
                for (int l = 0; l < in.lobes; ++l)
                    sum += hasWeights ? std::max(0.0f, weights[fine * in.lobes + l]) : 1.0;
                for (int l = 0; l < in.lobes; ++l)
                {
                    double wl = hasWeights ? std::max(0.0f, weights[fine * in.lobes + l]) : 1.0;
                    double norm = sum > 0.0 ? wl / sum : 0.0;
                    w[cell * in.lobes + l] += a * norm;
                    wPlain[cell * in.lobes + l] += v * norm;
                }
            }
    }
    in.ownSigma.resize(n);
    in.ownAlbedo.resize(n);
    in.ownWeights.resize(n * in.lobes);
    for (std::size_t cell = 0; cell < n; ++cell)
    {
        in.ownSigma[cell] = float(ext[cell] / vol[cell]);
        in.ownAlbedo[cell] = ext[cell] > 0.0 ? float(sca[cell] / ext[cell]) : 0.0f;
        for (int l = 0; l < in.lobes; ++l)
            in.ownWeights[cell * in.lobes + l] =
                float(sca[cell] > 0.0 ? w[cell * in.lobes + l] / sca[cell]
                                      : wPlain[cell * in.lobes + l] / vol[cell]);
    }
    in.sigma = in.ownSigma.data();
    in.albedo = in.ownAlbedo.data();
    in.weights = in.ownWeights.data();
}

VolumeGrid refinedGrid(const VolumeGrid& g, int r)
{
    if (r <= 1)
        return g;
    VolumeGrid c = g;
    c.nx = g.nx * r;
    c.ny = g.ny * r;
    c.nz = g.nz * r;
    c.dx = g.dx / r;
    c.dy = g.dy / r;
    c.zLevels.clear();
    for (int k = 0; k < g.nz; ++k)
        for (int q = 0; q < r; ++q)
            c.zLevels.push_back(g.zLevels[std::size_t(k)] + g.dz(k) * double(q) / double(r));
    c.zLevels.push_back(g.zLevels[std::size_t(g.nz)]);
    return c;
}

void refineInputs(const CloudVolume& volume, int r, LightInputs& in)
{
    prepareInputs(volume, 1, in);
    if (r <= 1)
        return;
    const VolumeGrid& g = volume.getGrid();
    in.grid = refinedGrid(g, r);
    const VolumeGrid& c = in.grid;
    const GridSampler sampler(g);
    const std::size_t n = c.voxelCount();
    const bool hasWeights = in.weights != nullptr;
    in.ownSigma.assign(n, 0.0f);
    in.ownAlbedo.assign(n, 0.0f);
    in.ownWeights.assign(hasWeights ? n * std::size_t(in.lobes) : 0, 0.0f);
    for (int k = 0; k < c.nz; ++k)
        for (int j = 0; j < c.ny; ++j)
            for (int i = 0; i < c.nx; ++i)
            {
                const osg::Vec3d p(c.origin.x() + (i + 0.5) * c.dx, c.origin.y() + (j + 0.5) * c.dy,
                                   c.origin.z() +
                                       0.5 * (c.zLevels[std::size_t(k)] + c.zLevels[std::size_t(k) + 1]));
                const std::size_t cell = c.index(i, j, k);
                in.ownSigma[cell] = sampler.sample(volume.getExtinction().data(), p);
                in.ownAlbedo[cell] = sampler.sample(volume.getAlbedo().data(), p);
                for (int l = 0; hasWeights && l < in.lobes; ++l)
                    in.ownWeights[cell * std::size_t(in.lobes) + std::size_t(l)] =
                        sampler.sample(volume.getPhaseWeights().data(), p, in.lobes, l);
            }
    in.sigma = in.ownSigma.data();
    in.albedo = in.ownAlbedo.data();
    in.weights = hasWeights ? in.ownWeights.data() : nullptr;
}

} // namespace osgClouds
