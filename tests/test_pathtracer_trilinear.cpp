// The path tracer's tests, continued from test_pathtracer.cpp.
#include "support/PathTracerTestUtil.h"

// The trilinear medium: the field the view pass samples (GridSampler).

namespace
{
/** A 5 x 4 x 4 field over [0, 50] x [0, 40] x non-uniform levels 0, 6, 16, 19, 32 m (or uniform
 *  ones, 8 m, from z = 3 m): extinction from a fixed pattern with empty cells among dense ones
 *  (0 to about 0.2 1/m), albedo 0.5 to 0.95, and two lobes (isotropic, HG 0.7) whose weights
 *  change from cell to cell. */
osg::ref_ptr<CloudVolume> patternedField(bool uniformLevels = false)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(5, 4, 4, osg::Vec3d(0, 0, 0), osg::Vec3d(10, 10, 8));
    f.grid.zLevels = uniformLevels ? std::vector<double>{3.0, 11.0, 19.0, 27.0, 35.0}
                                   : std::vector<double>{0.0, 6.0, 16.0, 19.0, 32.0};
    const std::size_t n = f.grid.voxelCount();
    f.extinction.resize(n);
    f.albedo.resize(n);
    f.phaseWeights.resize(2 * n);
    for (std::size_t c = 0; c < n; ++c)
    {
        const unsigned h = unsigned(c) * 2654435761u;
        f.extinction[c] = (h >> 29) < 2 ? 0.0f : float((h >> 20) % 200) * 1e-3f;
        f.albedo[c] = 0.5f + 0.45f * float((h >> 8) % 100) / 99.0f;
        f.phaseWeights[2 * c] = float((h >> 12) % 10) / 9.0f;
        f.phaseWeights[2 * c + 1] = 1.0f - 0.8f * f.phaseWeights[2 * c];
    }
    f.lobes.count = 2;
    f.lobes.kind = glm::ivec4(optics::CLOUDS_PHASE_ISOTROPIC, optics::CLOUDS_PHASE_HG, 0, 0);
    f.lobes.param = glm::dvec4(0.0, 0.7, 0.0, 0.0);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    EXPECT_TRUE(v.valid()) << report.error;
    return v;
}

/** The part of the segment from a to b inside the grid's box, as parameters in [0, 1]; false
 *  when it misses. */
bool clipToGrid(const CloudVolume& v, const osg::Vec3d& a, const osg::Vec3d& b, double& t0, double& t1)
{
    const osg::BoundingBoxd box = v.getGrid().bounds();
    t0 = 0.0;
    t1 = 1.0;
    for (int k = 0; k < 3; ++k)
    {
        const double d = b[k] - a[k];
        if (d == 0.0)
        {
            if (a[k] < box._min[k] || a[k] > box._max[k])
                return false;
            continue;
        }
        double s0 = (box._min[k] - a[k]) / d, s1 = (box._max[k] - a[k]) / d;
        if (s0 > s1)
            std::swap(s0, s1);
        t0 = std::max(t0, s0);
        t1 = std::min(t1, s1);
    }
    return t1 > t0;
}

/** The integral of GridSampler's extinction from a to b by the midpoint rule, steps points over
 *  the part of the segment inside the grid's box (the medium ends there; clipping first keeps
 *  the jump at the faces out of the rule's error). */
double quadratureDepth(const CloudVolume& v, const osg::Vec3d& a, const osg::Vec3d& b, int steps)
{
    const GridSampler sampler(v.getGrid());
    double t0, t1;
    if (!clipToGrid(v, a, b, t0, t1))
        return 0.0;
    const osg::Vec3d p0 = a + (b - a) * t0, p1 = a + (b - a) * t1;
    const double h = (p1 - p0).length() / steps;
    double tau = 0.0;
    for (int i = 0; i < steps; ++i)
        tau += double(sampler.sample(v.getExtinction().data(), p0 + (p1 - p0) * ((i + 0.5) / steps))) * h;
    return tau;
}

PathTracerSettings trilinear(std::uint64_t paths, std::uint32_t seed = 7, int threads = 0)
{
    PathTracerSettings s = settings(paths, seed, threads);
    s.medium = PathTracerSettings::TRILINEAR;
    return s;
}
} // namespace

TEST(PathTracerTrilinear, OpticalDepthIsTheIntegralOfTheTrilinearField)
{
    // Oblique segments through the box, one starting inside, one along a row of cell centres, one
    // entering and leaving through the clamped margins, one crossing every level; on non-uniform
    // and on uniform levels (the tracer walks the two differently).
    const osg::Vec3d segments[][2] = {{osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},
                                      {osg::Vec3d(12, 7, 9), osg::Vec3d(44, 31, 25)},
                                      {osg::Vec3d(-10, 15, 11), osg::Vec3d(60, 15, 11)},
                                      {osg::Vec3d(2, 38, -3), osg::Vec3d(48, 1, 35)},
                                      {osg::Vec3d(25, 20, -5), osg::Vec3d(25.5, 20.2, 40)}};
    for (bool uniformLevels : {false, true})
        for (const auto& s : segments)
        {
            osg::ref_ptr<CloudVolume> field = patternedField(uniformLevels);
            const double exact = tracedOpticalDepth(*field, s[0], s[1], PathTracerSettings::TRILINEAR);
            const double fine = quadratureDepth(*field, s[0], s[1], 200000);
            EXPECT_NEAR(exact, fine, 1e-6 * fine + 1e-9) << "from " << s[0].x() << ", " << s[0].y() << ", "
                                                         << s[0].z() << (uniformLevels ? ", uniform" : "");
            EXPECT_GT(fine, 0.1);
        }
    osg::ref_ptr<CloudVolume> v = patternedField();
    // Many segments at once: the same depths.
    const std::vector<double> batch =
        tracedOpticalDepths(*v, {segments[0][0], segments[1][0]}, {segments[0][1], segments[1][1]},
                            PathTracerSettings::TRILINEAR);
    ASSERT_EQ(batch.size(), 2u);
    EXPECT_EQ(batch[1],
              tracedOpticalDepth(*v, segments[1][0], segments[1][1], PathTracerSettings::TRILINEAR));
    EXPECT_TRUE(tracedOpticalDepths(*v, {segments[0][0]}, {}, PathTracerSettings::TRILINEAR).empty());
    // The piecewise-constant medium is CloudVolume::opticalDepth.
    EXPECT_EQ(tracedOpticalDepth(*v, segments[0][0], segments[0][1], PathTracerSettings::PIECEWISE_CONSTANT),
              v->opticalDepth(segments[0][0], segments[0][1]));
    // Outside the box, and degenerate segments.
    EXPECT_EQ(tracedOpticalDepth(*v, osg::Vec3d(-10, -10, -10), osg::Vec3d(-10, 60, -10),
                                 PathTracerSettings::TRILINEAR),
              0.0);
    EXPECT_EQ(tracedOpticalDepth(*v, osg::Vec3d(5, 5, 5), osg::Vec3d(5, 5, 5), PathTracerSettings::TRILINEAR),
              0.0);
    osg::ref_ptr<CloudVolume> empty = new CloudVolume;
    EXPECT_EQ(
        tracedOpticalDepth(*empty, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1), PathTracerSettings::TRILINEAR),
        0.0);
}

TEST(PathTracerTrilinear, TransmittanceOfDeltaTrackingIsExpMinusTheTrilinearDepth)
{
    const std::uint64_t n = 400000;
    const osg::Vec3d segments[][2] = {{osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},
                                      {osg::Vec3d(12, 7, 9), osg::Vec3d(30, 20, 15)},
                                      {osg::Vec3d(48, 2, 31), osg::Vec3d(3, 37, 1)}};
    for (bool uniformLevels : {false, true})
        for (const auto& s : segments)
        {
            osg::ref_ptr<CloudVolume> v = patternedField(uniformLevels);
            const double expected = std::exp(-quadratureDepth(*v, s[0], s[1], 200000));
            ASSERT_GT(expected, 0.005);
            ASSERT_LT(expected, 0.98);
            const TransmittanceEstimate t = traceTransmittance(*v, s[0], s[1], trilinear(n, 3));
            ASSERT_TRUE(t.error.empty()) << t.error;
            EXPECT_EQ(t.paths, n);
            const double se = std::sqrt(expected * (1.0 - expected) / double(n));
            EXPECT_NEAR(t.T, expected, 4.0 * se)
                << "from " << s[0].x() << ", " << s[0].y() << ", " << s[0].z();
        }
}

// Where the two media differ: a ray along x at y = 7.5 m lies in the first row of cells (y in
// [0, 10)), all empty, while the trilinear field there blends in the dense second row (fy = 0.25).
TEST(PathTracerTrilinear, TracesTheTrilinearFieldNotTheCells)
{
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(4, 3, 1, osg::Vec3d(0, 0, 0), osg::Vec3d(10, 10, 10));
    f.extinction = {0, 0, 0, 0, 0.08f, 0.08f, 0.08f, 0.08f, 0, 0, 0, 0};
    f.albedo.assign(1, 0.9f);
    f.lobes = PhaseLobes::single(optics::CLOUDS_PHASE_ISOTROPIC);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> v = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(v.valid()) << report.error;
    const osg::Vec3d a(-1, 7.5, 5), b(41, 7.5, 5);
    // 0.25 * 0.08 over 40 m.
    EXPECT_NEAR(tracedOpticalDepth(*v, a, b, PathTracerSettings::TRILINEAR), 0.8, 1e-6);
    EXPECT_EQ(tracedOpticalDepth(*v, a, b, PathTracerSettings::PIECEWISE_CONSTANT), 0.0);
    const std::uint64_t n = 100000;
    const TransmittanceEstimate tri = traceTransmittance(*v, a, b, trilinear(n));
    const TransmittanceEstimate cells = traceTransmittance(*v, a, b, settings(n));
    const double expected = std::exp(-0.8);
    EXPECT_NEAR(tri.T, expected, 4.0 * std::sqrt(expected * (1.0 - expected) / double(n)));
    EXPECT_EQ(cells.T, 1.0);
}

// Single scattering of a thin ray through the patterned field, against its integral by
// quadrature of GridSampler's fields:
//   L = int sigma(s) albedo(s) p_s(theta) exp(-tau_view(s)) exp(-tau_sun(s)) ds,
// p_s the mixture of the lobes with the weights sampled at s. The piecewise-constant medium,
// traced the same way, is far from it: the test tells the media apart.
TEST(PathTracerTrilinear, SingleScatteringMatchesTheTrilinearIntegral)
{
    osg::ref_ptr<CloudVolume> v = patternedField();
    const GridSampler sampler(v->getGrid());
    const osg::Vec3d eye(-40, -12, 3), target(30, 25, 20);
    osg::Vec3d sun(0.4, -0.5, 1.0);
    sun.normalize();
    ReferenceCamera cam;
    cam.eye = eye;
    cam.center = target;
    cam.fovyDeg = 0.01;
    cam.width = cam.height = 1;
    osg::Vec3d d = target - eye;
    d.normalize();

    // The view ray inside the box, by the midpoint rule.
    double t0, t1;
    ASSERT_TRUE(clipToGrid(*v, eye, eye + d * 200.0, t0, t1));
    const osg::Vec3d p0 = eye + d * (200.0 * t0);
    const int steps = 4000;
    const double h = 200.0 * (t1 - t0) / steps;
    const double cosTheta = d * sun;
    double tauView = 0.0, expected = 0.0;
    for (int i = 0; i < steps; ++i)
    {
        const osg::Vec3d p = p0 + d * ((i + 0.5) * h);
        const double sigma = sampler.sample(v->getExtinction().data(), p);
        optics::PhaseMixture m;
        m.kind = v->getLobes().kind;
        m.param = v->getLobes().param;
        m.beta = glm::dvec4(sampler.sample(v->getPhaseWeights().data(), p, 2, 0),
                            sampler.sample(v->getPhaseWeights().data(), p, 2, 1), 0.0, 0.0);
        const double tauSun = quadratureDepth(*v, p, p + sun * 100.0, 2000);
        // The view depth to the middle of the step, then the step's own.
        const double half = 0.5 * sigma * h;
        expected += sigma * h * sampler.sample(v->getAlbedo().data(), p) * optics::phaseMixture(m, cosTheta) *
                    std::exp(-(tauView + half)) * std::exp(-tauSun);
        tauView += 2.0 * half;
    }
    ASSERT_GT(tauView, 0.5);

    PathTracerSettings s = trilinear(1000000, 21);
    s.maxBounces = 1;
    const ReferenceImage tri = pathTraceImage(*v, sun, cam, s);
    ASSERT_TRUE(tri.error.empty()) << tri.error;
    EXPECT_NEAR(tri.radiance[0], expected, 3.5 * tri.stdError[0] + 1e-4 * expected)
        << "se " << tri.stdError[0];
    EXPECT_LT(tri.stdError[0], 0.01 * expected);
    PathTracerSettings c = settings(1000000, 21);
    c.maxBounces = 1;
    const ReferenceImage cells = pathTraceImage(*v, sun, cam, c);
    ASSERT_TRUE(cells.error.empty()) << cells.error;
    EXPECT_GT(std::fabs(cells.radiance[0] - expected), 10.0 * cells.stdError[0])
        << "the piecewise-constant cells give " << cells.radiance[0] << ", the trilinear field " << expected;
}

// The view pass marches the same medium: its transmittance along a ray, at many fixed steps,
// is exp(-tracedOpticalDepth) of the trilinear medium (and not of the cells).
TEST(PathTracerTrilinear, TheViewPassSeesTheSameMedium)
{
    for (bool uniformLevels : {false, true})
    {
        osg::ref_ptr<CloudVolume> v = patternedField(uniformLevels);
        osg::ref_ptr<LightVolume> light =
            new LightVolume(v->getGrid(), std::vector<float>(v->getGrid().voxelCount(), 0.0f),
                            osg::Vec3d(0, 0, 1), LightModel());
        RenderSettings settings;
        settings.steps = 20000;
        osg::ref_ptr<ReferenceRenderer> renderer = new ReferenceRenderer(*v, *light, settings);
        ASSERT_TRUE(renderer->valid()) << renderer->getError();
        const osg::Vec3d rays[][2] = {{osg::Vec3d(-5, 3, 2), osg::Vec3d(57, 36, 30)},
                                      {osg::Vec3d(48, 2, 31), osg::Vec3d(3, 37, 1)},
                                      {osg::Vec3d(25, -10, 16), osg::Vec3d(26, 50, 17)}};
        for (const auto& r : rays)
        {
            osg::Vec3d d = r[1] - r[0];
            d.normalize();
            const ViewRayResult view = renderer->marchRay(r[0], d);
            ASSERT_TRUE(view.hit);
            const double traced =
                tracedOpticalDepth(*v, r[0], r[0] + d * 1000.0, PathTracerSettings::TRILINEAR);
            const double cells = v->opticalDepth(r[0], r[0] + d * 1000.0);
            EXPECT_NEAR(-std::log(view.transmittance), traced, 1e-4 * traced)
                << (uniformLevels ? "uniform" : "");
            EXPECT_GT(std::fabs(cells - traced), 0.01 * traced)
                << "a ray the two media see alike tells nothing";
        }
    }
}

// A homogeneous box is the same medium either way: full multiple scattering agrees within noise.
TEST(PathTracerTrilinear, HomogeneousMediumMatchesThePiecewiseConstantOne)
{
    const double L = 100.0;
    osg::ref_ptr<CloudVolume> v = cube(4, L, 0.03f, 0.97f, optics::CLOUDS_PHASE_HG, 0.6);
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-2.0 * L, 0.3 * L, 0.8 * L);
    cam.center = osg::Vec3d(0.5 * L, 0.5 * L, 0.5 * L);
    cam.fovyDeg = 30.0;
    cam.width = 4;
    cam.height = 3;
    const osg::Vec3d sun(0.3, 0.6, 1.0);
    const ReferenceImage tri = pathTraceImage(*v, sun, cam, trilinear(20000, 4));
    const ReferenceImage cells = pathTraceImage(*v, sun, cam, settings(20000, 5));
    ASSERT_TRUE(tri.error.empty() && cells.error.empty()) << tri.error << cells.error;
    double sumTri = 0.0, sumCells = 0.0, var = 0.0;
    for (std::size_t k = 0; k < tri.radiance.size(); ++k)
    {
        const double se = std::hypot(tri.stdError[k], cells.stdError[k]);
        EXPECT_NEAR(tri.radiance[k], cells.radiance[k], 4.0 * se + 1e-12) << k;
        sumTri += tri.radiance[k];
        sumCells += cells.radiance[k];
        var += se * se;
    }
    ASSERT_GT(sumCells, 0.0);
    EXPECT_NEAR(sumTri, sumCells, 3.0 * std::sqrt(var));
    // And the direct transmittance through it.
    const osg::Vec3d a(-5, 20, 30), b(105, 80, 70);
    const TransmittanceEstimate t = traceTransmittance(*v, a, b, trilinear(200000));
    const double expected = std::exp(-v->opticalDepth(a, b));
    EXPECT_NEAR(t.T, expected, 4.0 * std::sqrt(expected * (1.0 - expected) / 200000.0));
    EXPECT_NEAR(tracedOpticalDepth(*v, a, b, PathTracerSettings::TRILINEAR), v->opticalDepth(a, b), 1e-5);
}

TEST(PathTracerTrilinear, DeterministicAndIndependentOfThreadCount)
{
    osg::ref_ptr<CloudVolume> v = patternedField();
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-60, 20, 40);
    cam.center = osg::Vec3d(25, 20, 16);
    cam.fovyDeg = 40.0;
    cam.width = 6;
    cam.height = 5;
    const ReferenceImage a = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, trilinear(300, 5, 1));
    const ReferenceImage b = pathTraceImage(*v, osg::Vec3d(0.2, 0.5, 1.0), cam, trilinear(300, 5, 2));
    ASSERT_TRUE(a.error.empty() && b.error.empty()) << a.error << b.error;
    double sum = 0.0;
    for (std::size_t k = 0; k < a.radiance.size(); ++k)
    {
        EXPECT_EQ(a.radiance[k], b.radiance[k]) << k;
        EXPECT_EQ(a.stdError[k], b.stdError[k]) << k;
        sum += a.radiance[k];
    }
    EXPECT_GT(sum, 0.0);
}

TEST(PathTracerTrilinear, RejectsAnUnknownMedium)
{
    osg::ref_ptr<CloudVolume> v = cube(2, 10.0, 0.1f, 0.9f);
    PathTracerSettings s = settings(10);
    s.medium = PathTracerSettings::Medium(7);
    const ReferenceImage img = pathTraceImage(*v, osg::Vec3d(0, 0, 1), axisCamera(10.0), s);
    EXPECT_NE(img.error.find("medium = 7"), std::string::npos) << img.error;
    EXPECT_NE(traceTransmittance(*v, osg::Vec3d(0, 0, 0), osg::Vec3d(1, 1, 1), s).error.find("medium = 7"),
              std::string::npos);
}
