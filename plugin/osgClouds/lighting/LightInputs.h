// Private to the library (not installed): the fields the lighting reads, at the light's
// resolution (the density grid, or blocks of f x f x f of its cells), shared by the sweep of the
// direct light (LightModel.cpp) and the photon tracing of the scattered light (ScatteredLight.cpp).
#ifndef OSGCLOUDS_LIGHTINPUTS_H
#define OSGCLOUDS_LIGHTINPUTS_H

#include <osgClouds/CloudVolume>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>

#include <cstddef>
#include <vector>

namespace osgClouds
{
class LightPacer;

const int kMaxLobes = 4;

// The fields lighting reads, at light resolution: the volume's own arrays when downsample is 1,
// otherwise owned averages.
struct LightInputs
{
    VolumeGrid grid;
    const float* sigma = nullptr;
    const float* albedo = nullptr;
    const float* weights = nullptr; // lobes per cell, not normalised; null: one isotropic lobe
    int lobes = 1;
    glm::ivec4 kind = glm::ivec4(optics::CLOUDS_PHASE_ISOTROPIC);
    glm::dvec4 param = glm::dvec4(0.0);
    std::vector<float> ownSigma, ownAlbedo, ownWeights;
};

/** The light grid of density grid g at downsample f: blocks of f x f x f cells (a partial last
 *  block counts), the levels every f-th of g's. */
VolumeGrid lightGrid(const VolumeGrid& g, int f);

/** The photon grid at downsample f: lightGrid's, except that a uniform density grid whose level
 *  count f does not divide gets uniform levels over the same height (not a shorter last one). */
VolumeGrid photonGrid(const VolumeGrid& g, int f);

/** v resized to n copies of value, a megabyte at a time with pacer->beforeSlab() before each
 *  when there is a pacer: the first touch of fresh memory is what costs (on this project's
 *  machine 32 MB took 130 ms, beside the frames of a paced relight when done at once). */
void growInSlabs(std::vector<float>& v, std::size_t n, float value, LightPacer* pacer);

/** The inputs at downsample f: the volume's own arrays at 1, otherwise averages over blocks
 *  (extinction by volume, albedo by extinction, lobe weights by scattering) on lightGrid's grid,
 *  or photonGrid's with uniformLevels. Under a pacer, pacer->beforeSlab() before each density
 *  level averaged. */
void prepareInputs(const CloudVolume& volume, int f, LightInputs& in, bool uniformLevels = false,
                   LightPacer* pacer = nullptr);

/** Density grid g with each cell split into r x r x r (its levels each split in r equal parts). */
VolumeGrid refinedGrid(const VolumeGrid& g, int r);

/** The inputs on refinedGrid(volume's grid, r): the volume's medium as the view pass reconstructs
 *  it (trilinear between cell centres, GridSampler) at each fine cell's centre; r = 1 is
 *  prepareInputs at 1. */
void refineInputs(const CloudVolume& volume, int r, LightInputs& in);

/** Normalised lobe weights of a cell. */
inline void cellWeights(const LightInputs& in, std::size_t cell, float* out)
{
    if (!in.weights)
    {
        out[0] = 1.0f;
        return;
    }
    float sum = 0.0f;
    for (int l = 0; l < in.lobes; ++l)
    {
        float w = in.weights[cell * in.lobes + l];
        out[l] = w > 0.0f ? w : 0.0f;
        sum += out[l];
    }
    for (int l = 0; l < in.lobes; ++l)
        out[l] = sum > 0.0f ? out[l] / sum : (l == 0 ? 1.0f : 0.0f);
}

} // namespace osgClouds

#endif
