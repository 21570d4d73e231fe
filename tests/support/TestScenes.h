// Scene helpers shared by the tests of the view pass (test_reference_renderer, test_glsl_raycast,
// test_cloudnode): the small procedural cloud, its outside camera, a volume's fields moved onto
// another grid, and the parity comparison of an image against ReferenceRenderer's.
//
// Header-only. It includes OSG through the osgClouds headers, so a test that needs the GL
// prototypes first (test_glsl_raycast) includes its GL headers before this one.
#ifndef OSGCLOUDS_TESTS_SUPPORT_TESTSCENES_H
#define OSGCLOUDS_TESTS_SUPPORT_TESTSCENES_H

#include <osgClouds/CloudVolume>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/reference/ReferenceRenderer>

#include <osg/Vec3d>
#include <osg/ref_ptr>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

namespace testscenes
{
// Tolerances of a GPU image against the CPU one, per image: radiance relative to the CPU image's
// largest radiance, alpha absolute. Only arithmetic differs: the march runs in float instead of
// double, exp and division are approximate, and the texture unit does the trilinear blend.
// llvmpipe filters 32-bit float textures with float weights; measured (Mesa 22.3.6, LLVM 15)
// over the five parity cases of test_glsl_raycast: mean |diff| of radiance 5.5e-8 .. 1.3e-7, of
// alpha 2.3e-8 .. 1.3e-7; largest pixel |diff| of radiance 2.5e-6 .. 6.1e-6, of alpha 1.2e-7 ..
// 6.9e-6. The limits sit about 80x (mean) and 30x (max) above those. Each deliberate mistake of
// GlslRaycast.TolerancesCatchAWrongMethod moves the mean by 8.7e-4 (half a light cell's shift) to
// 6.9e-2, 87x to 6900x the mean limit. CloudNode feeds its shader the same float data (32-bit
// float textures, the eye from the inverse model-view matrix in double), so the same limits hold
// for test_cloudnode.
//
// Not covered by these limits: a GPU whose filter weights are fixed-point (8 fractional bits on
// many), or half-float textures (R16F, relative quantisation 2^-11), which would need about
// 1e-3 of the peak; they would also hide the smallest of the controls, so these tests stay on
// llvmpipe with 32-bit float textures.
const double kMeanRadianceTol = 1e-5;
const double kMeanAlphaTol = 1e-5;
const double kMaxRadianceTol = 2e-4;
const double kMaxAlphaTol = 2e-4;

/** The small procedural cloud: 24 x 24 x 12 cells over 3 km x 3 km x 2 km. */
inline osgClouds::ProceduralCumulusParams smallCloudParams()
{
    osgClouds::ProceduralCumulusParams p;
    p.nx = p.ny = 24;
    p.nz = 12;
    p.sizeX = p.sizeY = 3000.0;
    p.height = 2000.0;
    p.cloudBase = 300.0;
    p.cloudTop = 1800.0;
    p.coverage = 0.5;
    p.peakExtinction = 0.01;
    return p;
}

/** The small cloud itself (a test failure when it cannot be made). */
inline osg::ref_ptr<osgClouds::CloudVolume> smallCloudVolume()
{
    std::string error;
    osg::ref_ptr<osgClouds::CloudVolume> volume =
        osgClouds::makeProceduralCumulus(smallCloudParams(), &error);
    EXPECT_TRUE(volume.valid()) << error;
    return volume;
}

/** The camera outside the small cloud, looking at it from the south-west and a little below. */
inline osgClouds::ReferenceCamera outsideCamera(int width, int height)
{
    osgClouds::ReferenceCamera c;
    c.eye = osg::Vec3d(-4000.0, -3500.0, 600.0);
    c.center = osg::Vec3d(0.0, 0.0, 900.0);
    c.fovyDeg = 40.0;
    c.width = width;
    c.height = height;
    return c;
}

/** The fields of a volume, as create() takes them. */
inline osgClouds::CloudVolume::Fields fieldsOf(const osgClouds::CloudVolume& volume)
{
    osgClouds::CloudVolume::Fields f;
    f.grid = volume.getGrid();
    f.extinction = volume.getExtinction();
    f.albedo = volume.getAlbedo();
    f.lobes = volume.getLobes();
    f.phaseWeights = volume.getPhaseWeights();
    return f;
}

/** Makes a volume of fields (REJECT; a test failure when they are refused). */
inline osg::ref_ptr<osgClouds::CloudVolume> makeVolume(const osgClouds::CloudVolume::Fields& fields)
{
    osgClouds::CloudVolume::Report report;
    osg::ref_ptr<osgClouds::CloudVolume> volume =
        osgClouds::CloudVolume::create(fields, osgClouds::CloudVolume::REJECT, report);
    EXPECT_TRUE(volume.valid()) << report.error;
    return volume;
}

/** The fields of volume on grid instead of its own (the same cell count). */
inline osg::ref_ptr<osgClouds::CloudVolume> withGrid(const osgClouds::CloudVolume& volume,
                                                     const osgClouds::VolumeGrid& grid)
{
    osgClouds::CloudVolume::Fields f = fieldsOf(volume);
    f.grid = grid;
    return makeVolume(f);
}

/** grid with its levels made non-uniform over [0, height]: thin at the bottom, 1 : 1 + 0.25 (nz - 1)
 *  to the top. */
inline osgClouds::VolumeGrid withNonUniformLevels(osgClouds::VolumeGrid grid, double height)
{
    double total = 0.0;
    for (int k = 0; k < grid.nz; ++k)
        total += 1.0 + 0.25 * k;
    grid.zLevels.assign(1, 0.0);
    for (int k = 0; k < grid.nz; ++k)
        grid.zLevels.push_back(grid.zLevels.back() + height * (1.0 + 0.25 * k) / total);
    grid.zLevels.back() = height;
    return grid;
}

/** An image against the CPU one. */
struct Difference
{
    double peak = 0.0;
    double meanRadiance = 0.0, maxRadiance = 0.0; // relative to peak
    double meanAlpha = 0.0, maxAlpha = 0.0;
    int covered = 0; // pixels with alpha > 0 on the CPU
    int overMax = 0; // pixels beyond kMaxRadianceTol or kMaxAlphaTol
};

/** Image against cpu (both with radiance and alpha, row-major, of the same size). */
template <class Image> Difference compare(const osgClouds::RenderedImage& cpu, const Image& image)
{
    Difference d;
    d.peak = std::max(1e-30, double(*std::max_element(cpu.radiance.begin(), cpu.radiance.end())));
    for (std::size_t i = 0; i < cpu.radiance.size(); ++i)
    {
        const double r = std::abs(double(image.radiance[i]) - double(cpu.radiance[i])) / d.peak;
        const double a = std::abs(double(image.alpha[i]) - double(cpu.alpha[i]));
        d.meanRadiance += r;
        d.meanAlpha += a;
        d.maxRadiance = std::max(d.maxRadiance, r);
        d.maxAlpha = std::max(d.maxAlpha, a);
        d.covered += cpu.alpha[i] > 0.0f ? 1 : 0;
        d.overMax += r > kMaxRadianceTol || a > kMaxAlphaTol ? 1 : 0;
    }
    d.meanRadiance /= double(cpu.radiance.size());
    d.meanAlpha /= double(cpu.radiance.size());
    return d;
}

inline std::string describe(const Difference& d)
{
    char s[256];
    std::snprintf(
        s, sizeof(s),
        "peak %.5g, mean |diff| radiance %.3g (of peak), alpha %.3g; max radiance %.3g, alpha %.3g; "
        "%d covered pixels, %d beyond the max limits",
        d.peak, d.meanRadiance, d.meanAlpha, d.maxRadiance, d.maxAlpha, d.covered, d.overMax);
    return s;
}

/** Pixels allowed beyond the max limits when the step count comes from stepCells: the ray's
 *  n = ceil(c L / stepCells - 1/256) is computed in float on the GPU and in double on the CPU, and
 *  where the value lies within rounding of an integer the two march n and n + 1 steps; each such
 *  pixel moves by the march's own discretisation error. The mean limits hold as they are. */
inline int stepCountOutliersAllowed(const Difference& d)
{
    return std::max(3, d.covered / 100);
}

/** Prints d ("[ parity   ]") and holds it to the tolerances; the cloud must cover more than a
 *  tenth of the pixels. With stepCountOutliers, a few pixels (stepCountOutliersAllowed) may exceed
 *  the max limits. */
inline void expectWithinParityTolerances(const Difference& d, int pixels, const std::string& what,
                                         bool stepCountOutliers = false)
{
    std::printf("[ parity   ] %s: %s\n", what.c_str(), describe(d).c_str());
    EXPECT_GT(d.covered, pixels / 10) << what << ": the cloud should fill part of the image";
    EXPECT_LT(d.meanRadiance, kMeanRadianceTol) << what << ": " << describe(d);
    EXPECT_LT(d.meanAlpha, kMeanAlphaTol) << what << ": " << describe(d);
    if (stepCountOutliers)
    {
        EXPECT_LE(d.overMax, stepCountOutliersAllowed(d)) << what << ": " << describe(d);
        EXPECT_LT(d.maxRadiance, 50.0 * kMaxRadianceTol) << what << ": " << describe(d);
        EXPECT_LT(d.maxAlpha, 50.0 * kMaxAlphaTol) << what << ": " << describe(d);
        return;
    }
    EXPECT_LT(d.maxRadiance, kMaxRadianceTol) << what << ": " << describe(d);
    EXPECT_LT(d.maxAlpha, kMaxAlphaTol) << what << ": " << describe(d);
}
} // namespace testscenes

#endif
