// Helpers of the CPU view pass's tests (tests/test_reference_renderer.cpp and
// tests/test_reference_renderer_work.cpp, one executable).
#ifndef OSGCLOUDS_TESTS_REFERENCERENDERERTESTUTIL_H
#define OSGCLOUDS_TESTS_REFERENCERENDERERTESTUTIL_H

#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/Random>
#include <osgClouds/reference/ReferenceRenderer>

#include "support/TestScenes.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace referencetest
{
const double kSchlickK = 0.8;
const float kW0 = 0.2f; // Rayleigh weight
const float kW1 = 0.8f; // Schlick weight

/** A volume on grid with per-cell extinction, albedo and two lobe weights (Rayleigh, Schlick k). */
inline osg::ref_ptr<CloudVolume> makeVolume(const VolumeGrid& grid, const std::vector<float>& sigma,
                                            const std::vector<float>& albedo, const std::vector<float>& w0,
                                            const std::vector<float>& w1, double k = kSchlickK)
{
    CloudVolume::Fields f;
    f.grid = grid;
    f.extinction = sigma;
    f.albedo = albedo;
    f.lobes = PhaseLobes::rayleighSchlick(k);
    const std::size_t n = grid.voxelCount();
    f.phaseWeights.resize(2 * n);
    for (std::size_t c = 0; c < n; ++c)
    {
        f.phaseWeights[2 * c] = w0.size() == 1 ? w0[0] : w0[c];
        f.phaseWeights[2 * c + 1] = w1.size() == 1 ? w1[0] : w1[c];
    }
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** A homogeneous box of nx * ny * nz cells of size h (levels, when given, replace the z spacing). */
inline osg::ref_ptr<CloudVolume> homogeneous(int nx, int ny, int nz, double h, float sigma, float albedo,
                                             const std::vector<double>& levels = {})
{
    VolumeGrid g = VolumeGrid::uniform(nx, ny, nz, osg::Vec3d(0, 0, 0), osg::Vec3d(h, h, h));
    if (!levels.empty())
        g.zLevels = levels;
    return makeVolume(g, std::vector<float>(g.voxelCount(), sigma), {albedo}, {kW0}, {kW1});
}

inline osg::ref_ptr<LightVolume> uniformLight(const VolumeGrid& grid, float value, const osg::Vec3d& sun)
{
    return new LightVolume(grid, std::vector<float>(grid.voxelCount(), value), sun, LightModel());
}

inline double mixturePhase(double w0, double w1, double cosTheta, double k = kSchlickK)
{
    return (w0 * optics::phaseRayleigh(cosTheta) + w1 * optics::phaseSchlick(k, cosTheta)) / (w0 + w1);
}

inline RenderSettings settings(int steps, bool jitter = false, int threads = 0)
{
    RenderSettings s;
    s.steps = steps;
    s.jitter = jitter;
    s.threads = threads;
    return s;
}

/** Piecewise-linear interpolation through (xs, ys), clamped to the end values. */
inline double interp(const std::vector<double>& xs, const std::vector<double>& ys, double x)
{
    if (x <= xs.front())
        return ys.front();
    if (x >= xs.back())
        return ys.back();
    std::size_t i = std::size_t(std::upper_bound(xs.begin(), xs.end(), x) - xs.begin()) - 1;
    const double t = (x - xs[i]) / (xs[i + 1] - xs[i]);
    return ys[i] + t * (ys[i + 1] - ys[i]);
}

/** A small procedural cloud (about 3 km across) and its single-scattering light. */
struct SmallCloud
{
    osg::ref_ptr<CloudVolume> volume;
    osg::ref_ptr<LightVolume> light;
    ReferenceCamera camera;
};

inline SmallCloud smallCloud(LightModel::Mode mode = LightModel::SINGLE)
{
    SmallCloud c;
    c.volume = testscenes::smallCloudVolume();
    LightModel m;
    m.mode = mode;
    LightResult r = computeLight(*c.volume, osg::Vec3d(0.5, 0.3, 0.6), m);
    EXPECT_TRUE(r.error.empty()) << r.error;
    c.light = r.light;
    c.camera = testscenes::outsideCamera(32, 24);
    return c;
}

inline double maxAbsDiff(const std::vector<float>& a, const std::vector<float>& b)
{
    double d = 0.0;
    for (std::size_t i = 0; i < a.size(); ++i)
        d = std::max(d, std::abs(double(a[i]) - double(b[i])));
    return d;
}

inline double maxOf(const std::vector<float>& a)
{
    return a.empty() ? 0.0 : double(*std::max_element(a.begin(), a.end()));
}

const osg::Vec3d kSun = osg::Vec3d(0.3, -0.4, 0.8) / osg::Vec3d(0.3, -0.4, 0.8).length();
} // namespace referencetest

using namespace referencetest;

#endif
