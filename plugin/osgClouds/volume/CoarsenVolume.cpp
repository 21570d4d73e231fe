/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// coarsenVolume: a volume averaged over blocks of cells (<osgClouds/CloudVolume>).
#include <osgClouds/CloudVolume>

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <string>
#include <vector>

#define LC "[osgClouds::CloudVolume] "

namespace osgClouds
{

osg::ref_ptr<CloudVolume> coarsenVolume(const CloudVolume& volume, int fx, int fy, int fz, std::string& error)
{
    const VolumeGrid& g = volume.getGrid();
    if (fx < 1 || fy < 1 || fz < 1)
    {
        error = "coarsenVolume: factors " + std::to_string(fx) + " x " + std::to_string(fy) + " x " +
                std::to_string(fz) + " must each be at least 1";
        return nullptr;
    }
    if (g.voxelCount() == 0)
    {
        error = "coarsenVolume: the volume has no cells";
        return nullptr;
    }
    const int nx = (g.nx + fx - 1) / fx, ny = (g.ny + fy - 1) / fy, nz = (g.nz + fz - 1) / fz;
    CloudVolume::Fields f;
    f.grid.nx = nx;
    f.grid.ny = ny;
    f.grid.nz = nz;
    f.grid.origin = g.origin;
    f.grid.dx = g.dx * fx;
    f.grid.dy = g.dy * fy;
    for (int k = 0; k < nz; ++k)
        f.grid.zLevels.push_back(g.zLevels[std::size_t(k * fz)]);
    f.grid.zLevels.push_back(g.zLevels.back());
    f.lobes = volume.getLobes();
    f.geo = volume.getGeoReference();
    const std::size_t lobes = std::size_t(f.lobes.count);
    const std::size_t n = f.grid.voxelCount();
    std::vector<double> mass(n, 0.0), scatter(n, 0.0), weights(n * lobes, 0.0), albedoSum(n, 0.0),
        cells(n, 0.0);
    const std::vector<float>&sigma = volume.getExtinction(), &albedo = volume.getAlbedo(),
          &w = volume.getPhaseWeights();
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                const std::size_t c = g.index(i, j, k), C = f.grid.index(i / fx, j / fy, k / fz);
                const double v = g.dx * g.dy * g.dz(k);
                const double m = double(sigma[c]) * v, sc = m * double(albedo[c]);
                mass[C] += m;
                scatter[C] += sc;
                albedoSum[C] += double(albedo[c]) * v;
                cells[C] += v;
                double sum = 0.0;
                for (std::size_t l = 0; l < lobes; ++l)
                    sum += std::max(0.0f, w[c * lobes + l]);
                if (sum > 0.0)
                    for (std::size_t l = 0; l < lobes; ++l)
                        weights[C * lobes + l] += sc * double(std::max(0.0f, w[c * lobes + l])) / sum;
            }
    f.extinction.resize(n);
    f.albedo.resize(n);
    f.phaseWeights.resize(n * lobes);
    for (int K = 0; K < nz; ++K)
        for (int J = 0; J < ny; ++J)
            for (int I = 0; I < nx; ++I)
            {
                const std::size_t C = f.grid.index(I, J, K);
                const double v = f.grid.dx * f.grid.dy * f.grid.dz(K);
                f.extinction[C] = float(mass[C] / v);
                f.albedo[C] = float(mass[C] > 0.0 ? std::min(1.0, scatter[C] / mass[C])
                                                  : (cells[C] > 0.0 ? albedoSum[C] / cells[C] : 1.0));
                for (std::size_t l = 0; l < lobes; ++l)
                    f.phaseWeights[C * lobes + l] =
                        float(scatter[C] > 0.0 ? weights[C * lobes + l] / scatter[C] : 1.0 / double(lobes));
            }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> out = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    if (!out)
        error = "coarsenVolume: " + report.error;
    else
        out->setName(volume.getName());
    return out;
}

} // namespace osgClouds
