// Helpers of the CloudVolume tests (tests/test_cloudvolume.cpp and tests/test_cloudvolume_repair.cpp, one
// executable).
#ifndef OSGCLOUDS_TESTS_CLOUDVOLUMETESTUTIL_H
#define OSGCLOUDS_TESTS_CLOUDVOLUMETESTUTIL_H

#include <osgClouds/CloudVolume>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

using namespace osgClouds;

namespace cloudvolumetest
{
const double kNaN = std::numeric_limits<double>::quiet_NaN();
const double kInf = std::numeric_limits<double>::infinity();
const float kNaNf = std::numeric_limits<float>::quiet_NaN();
const float kInff = std::numeric_limits<float>::infinity();

// A grid with the given fields; extinction of cell c is sigma(c).
inline CloudVolume::Fields makeFields(const VolumeGrid& grid, const std::function<float(std::size_t)>& sigma)
{
    CloudVolume::Fields fields;
    fields.grid = grid;
    const std::size_t n = grid.voxelCount();
    fields.extinction.resize(n);
    for (std::size_t c = 0; c < n; ++c)
        fields.extinction[c] = sigma(c);
    fields.albedo.assign(1, 0.9f);
    return fields;
}

inline osg::ref_ptr<CloudVolume> makeVolume(CloudVolume::Fields fields)
{
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(fields), CloudVolume::REJECT, report);
    EXPECT_TRUE(volume.valid()) << report.error;
    return volume;
}

// A distinct extinction per cell, so that a wrong cell shows.
inline float distinctSigma(std::size_t c)
{
    return 0.01f * float(c % 17 + 1) + 0.001f * float(c % 5);
}

// The reference: each cell's box intersected with the segment on its own (slab method), no
// traversal. An axis the segment does not move along selects cells by the half-open rule, the far
// boundary belonging to the last cell, as CloudVolume documents.
inline double bruteForceDepth(const CloudVolume& volume, const osg::Vec3d& a, const osg::Vec3d& b)
{
    const VolumeGrid& g = volume.getGrid();
    const osg::Vec3d d = b - a;
    double sum = 0.0;
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = 0; i < g.nx; ++i)
            {
                const double lo[3] = {g.origin.x() + i * g.dx, g.origin.y() + j * g.dy,
                                      g.origin.z() + g.zLevels[k]};
                const double hi[3] = {g.origin.x() + (i + 1) * g.dx, g.origin.y() + (j + 1) * g.dy,
                                      g.origin.z() + g.zLevels[k + 1]};
                const bool last[3] = {i == g.nx - 1, j == g.ny - 1, k == g.nz - 1};
                double t0 = 0.0, t1 = 1.0;
                bool inside = true;
                for (int ax = 0; ax < 3 && inside; ++ax)
                {
                    if (d[ax] == 0.0)
                    {
                        inside = a[ax] >= lo[ax] && (a[ax] < hi[ax] || (last[ax] && a[ax] == hi[ax]));
                        continue;
                    }
                    double s0 = (lo[ax] - a[ax]) / d[ax], s1 = (hi[ax] - a[ax]) / d[ax];
                    if (s0 > s1)
                        std::swap(s0, s1);
                    t0 = std::max(t0, s0);
                    t1 = std::min(t1, s1);
                }
                if (inside && t1 > t0)
                    sum += double(volume.extinction(i, j, k)) * (t1 - t0);
            }
    return sum * d.length();
}

inline void expectRelNear(double expected, double actual, double rel)
{
    EXPECT_TRUE(std::isfinite(actual));
    EXPECT_NEAR(expected, actual, rel * std::max(std::abs(expected), 1e-300)) << "expected " << expected;
}

inline VolumeGrid validGrid()
{
    return VolumeGrid::uniform(2, 2, 2, osg::Vec3d(0.0, 0.0, 0.0), osg::Vec3d(1.0, 1.0, 1.0));
}

inline bool contains(const std::string& text, const std::string& part)
{
    return text.find(part) != std::string::npos;
}
} // namespace cloudvolumetest

using namespace cloudvolumetest;

#endif
