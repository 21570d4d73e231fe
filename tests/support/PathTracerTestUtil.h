// Helpers of the path tracer's tests (tests/test_pathtracer.cpp and tests/test_pathtracer_trilinear.cpp, one
// executable).
#ifndef OSGCLOUDS_TESTS_PATHTRACERTESTUTIL_H
#define OSGCLOUDS_TESTS_PATHTRACERTESTUTIL_H

#include "SlabIntegralEquation.h"

#include <osgClouds/CloudVolume>
#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/reference/ReferenceRenderer>

#include <gtest/gtest.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

using namespace osgClouds;

namespace pathtracertest
{
const double kPi = 3.14159265358979323846;

inline optics::PhaseMixture isotropic()
{
    return singleLobe<optics::PhaseMixture>(optics::CLOUDS_PHASE_ISOTROPIC, 0.0);
}

inline optics::PhaseMixture hg(double g)
{
    return singleLobe<optics::PhaseMixture>(optics::CLOUDS_PHASE_HG, g);
}

inline PathTracerSettings settings(std::uint64_t paths, std::uint32_t seed = 7, int threads = 0)
{
    PathTracerSettings s;
    s.paths = paths;
    s.seed = seed;
    s.threads = threads;
    return s;
}

// The acceptance rule: within 1 % of the reference or 3 standard errors, whichever is larger
// (and never tighter than the 5e-6 rounding of a five-decimal table entry).
inline double tolerance(double reference, double se)
{
    return std::max(std::max(0.01 * std::fabs(reference), 3.0 * se), 5e-6);
}

struct Case
{
    const char* source;
    double albedo;
    double tau;
    double mu0;
    optics::PhaseMixture phase;
    double R;
    double T;
};

inline void expectMatches(const Case& c, std::uint64_t paths)
{
    SlabResult r = traceSlab(c.albedo, c.tau, c.phase, settings(paths), c.mu0);
    ASSERT_TRUE(r.error.empty()) << r.error;
    EXPECT_EQ(r.paths, paths);
    EXPECT_NEAR(r.R, c.R, tolerance(c.R, r.R_se))
        << c.source << ": R = " << r.R << " +- " << r.R_se << ", published " << c.R;
    EXPECT_NEAR(r.T, c.T, tolerance(c.T, r.T_se))
        << c.source << ": T = " << r.T << " +- " << r.T_se << ", published " << c.T;
    // The criterion must stay meaningful: the noise is far below the 1 % band.
    EXPECT_LT(r.R_se, 0.005);
    EXPECT_LT(r.T_se, 0.005);
}

/** A homogeneous cube [0, L]^3 of n^3 cells, extinction sigma (1/m), albedo a, one phase lobe. */
inline osg::ref_ptr<CloudVolume> cube(int n, double L, float sigma, float albedo,
                                      int kind = optics::CLOUDS_PHASE_ISOTROPIC, double param = 0.0)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(n, n, n, osg::Vec3d(0, 0, 0), osg::Vec3d(L / n, L / n, L / n));
    f.extinction.assign(f.grid.voxelCount(), sigma);
    f.albedo.assign(1, albedo);
    f.lobes = PhaseLobes::single(kind, param);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** A one-pixel camera with a 0.01 degree field, looking along +x through (L/2, L/2, L/2). */
inline ReferenceCamera axisCamera(double L)
{
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-10.0 * L, 0.5 * L, 0.5 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.up = osg::Vec3d(0, 0, 1);
    cam.fovyDeg = 0.01;
    cam.width = 1;
    cam.height = 1;
    return cam;
}
} // namespace pathtracertest

using namespace pathtracertest;

#endif
