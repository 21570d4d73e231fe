// The CPU view pass's tests, continued from test_reference_renderer.cpp.
#include "support/ReferenceRendererTestUtil.h"

TEST(ReferenceRenderer, SingleScatteringAgreesWithThePathTracer)
{
    // The whole chain (camera, phase angle, sun normalisation, light volume, view pass) against
    // the path tracer limited to one scattering, in a homogeneous box where the trilinear view
    // pass and the tracer's constant cells are the same medium. What remains is the light grid's
    // interpolation of exp(-tau) between centres (0.2 optical depth per cell here) and noise.
    osg::ref_ptr<CloudVolume> v = homogeneous(8, 8, 8, 100.0, 0.002f, 0.9f);
    const osg::Vec3d sun = osg::Vec3d(0.4, 0.3, 0.85) / osg::Vec3d(0.4, 0.3, 0.85).length();
    LightModel m;
    m.mode = LightModel::SINGLE;
    LightResult light = computeLight(*v, sun, m);
    ASSERT_TRUE(light.error.empty()) << light.error;
    ReferenceCamera cam;
    cam.eye = osg::Vec3d(-900, -1200, 1300);
    cam.center = osg::Vec3d(400, 400, 400);
    cam.fovyDeg = 40.0;
    cam.width = cam.height = 24;
    const RenderedImage img = renderReference(*v, *light.light, cam, settings(256));
    ASSERT_TRUE(img.error.empty()) << img.error;
    PathTracerSettings pts;
    pts.paths = 1024;
    pts.maxBounces = 1;
    const ReferenceImage pt = pathTraceImage(*v, sun, cam, pts);
    ASSERT_TRUE(pt.error.empty()) << pt.error;

    // Pixels whose whole area sees the box (the tracer averages over the pixel, the view pass
    // takes its centre).
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light.light, settings(1));
    double sumView = 0.0, sumPt = 0.0, sumSe2 = 0.0;
    int n = 0;
    for (int y = 0; y < cam.height; ++y)
        for (int x = 0; x < cam.width; ++x)
        {
            bool inside = true;
            for (double ox : {0.0, 1.0})
                for (double oy : {0.0, 1.0})
                    inside = inside && r->marchRay(cam.eye, cam.rayDirection(x, y, ox, oy)).hit;
            if (!inside)
                continue;
            const std::size_t k = std::size_t(y) * cam.width + x;
            sumView += img.radiance[k];
            sumPt += pt.radiance[k];
            sumSe2 += double(pt.stdError[k]) * pt.stdError[k];
            ++n;
        }
    ASSERT_GT(n, 100);
    const double ratio = sumView / sumPt, ratioSe = std::sqrt(sumSe2) / sumPt;
    EXPECT_LT(ratioSe, 0.005);
    EXPECT_NEAR(ratio, 1.0, 0.01 + 4.0 * ratioSe) << n << " pixels";
}

TEST(ReferenceRenderer, StepCellsSetTheStepsOfEachRay)
{
    // A box of 10 x 10 x 10 cells of 100 m x 50 m x 25 m. Along x a ray crosses 10 cells, so
    // n = ceil(10 / stepCells), capped at steps; a diagonal ray counts the axis it crosses cells
    // fastest. The telescoping sum makes alpha independent of n.
    VolumeGrid g = VolumeGrid::uniform(10, 10, 10, osg::Vec3d(0, 0, 0), osg::Vec3d(100.0, 50.0, 25.0));
    osg::ref_ptr<CloudVolume> v =
        makeVolume(g, std::vector<float>(g.voxelCount(), 0.002f), {1.0f}, {kW0}, {kW1});
    osg::ref_ptr<LightVolume> light = uniformLight(v->getGrid(), 0.7f, kSun);
    const osg::Vec3d eye(-50.0, 225.0, 110.0), dir(1.0, 0.0, 0.0);
    for (double cells : {0.0, 0.01, 0.3, 1.0, 2.5, 9.99, 10.0, 11.0})
    {
        RenderSettings s = settings(64);
        s.stepCells = cells;
        osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, s);
        ASSERT_TRUE(r->valid()) << r->getError();
        const ViewRayResult ray = r->marchRay(eye, dir);
        const int expected =
            cells == 0.0 ? 64 : std::max(1, std::min(64, int(std::ceil(10.0 / cells - 1.0 / 256.0))));
        EXPECT_EQ(ray.steps, expected) << "stepCells " << cells;
        EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * 1000.0), 1e-12);
    }
    // Corner to corner: 10 cells on every axis at once, 21 steps of 0.48 cells.
    osg::Vec3d diag(1000.0, 500.0, 250.0);
    const double length = diag.normalize();
    RenderSettings s = settings(1000);
    s.stepCells = 0.48;
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, s);
    const ViewRayResult ray = r->marchRay(osg::Vec3d(0, 0, 0), diag);
    EXPECT_EQ(ray.steps, 21);
    EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * length), 1e-12);
    RenderSettings bad = settings(64);
    bad.stepCells = -1.0;
    EXPECT_NE(bad.validate().find("stepCells"), std::string::npos);
    bad.stepCells = std::numeric_limits<double>::quiet_NaN();
    EXPECT_NE(bad.validate().find("stepCells"), std::string::npos);
    bad = settings(64);
    bad.skipBlock = 0;
    EXPECT_NE(bad.validate().find("skipBlock"), std::string::npos);
}

TEST(ReferenceRenderer, EmptyMacroCellsHoldNoExtinctionAnywhere)
{
    // The property skipping rests on: a point of a macro cell whose value is 0 samples sigma = 0
    // (the block dilated by one cell covers every trilinear footprint), on uniform and
    // non-uniform levels and for several block sizes, at random points and at macro-cell faces.
    osg::ref_ptr<CloudVolume> base = testscenes::smallCloudVolume();
    osg::ref_ptr<CloudVolume> nonUniform =
        testscenes::withGrid(*base, testscenes::withNonUniformLevels(base->getGrid(), 2000.0));
    Pcg32 rng(11);
    for (const CloudVolume* v : {base.get(), nonUniform.get()})
        for (int block : {1, 2, 4, 8})
        {
            const EmptySpaceGrid e = EmptySpaceGrid::build(*v, block);
            const VolumeGrid& g = v->getGrid();
            ASSERT_EQ(e.nx, (g.nx + block - 1) / block);
            ASSERT_EQ(e.zBounds.size(), std::size_t(e.nz + 1));
            const GridSampler sampler(g);
            const osg::Vec3d corner = g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.front());
            int emptyPoints = 0;
            for (int n = 0; n < 20000; ++n)
            {
                const int i = int(rng.nextFloat() * e.nx), j = int(rng.nextFloat() * e.ny),
                          k = int(rng.nextFloat() * e.nz);
                if (e.maxExtinction[e.index(i, j, k)] != 0.0f)
                    continue;
                // A point of the cell, its faces included (u = 0 or 1 on an axis, a third of the time).
                auto coord = [&](double lo, double hi)
                {
                    const float u = rng.nextFloat();
                    return u < 0.15f ? lo : u > 0.85f ? hi : lo + (hi - lo) * double(rng.nextFloat());
                };
                const osg::Vec3d local(coord(i * e.sizeX, std::min((i + 1) * e.sizeX, g.nx * g.dx)),
                                       coord(j * e.sizeY, std::min((j + 1) * e.sizeY, g.ny * g.dy)),
                                       coord(e.zBounds[k], e.zBounds[k + 1]));
                ASSERT_EQ(sampler.sample(v->getExtinction().data(), corner + local), 0.0f)
                    << "block " << block << ", macro cell " << i << " " << j << " " << k;
                ++emptyPoints;
            }
            if (block <= 4)
            {
                EXPECT_GT(e.emptyShare(), 0.05) << "block " << block << ": the test needs empty cells";
                EXPECT_GT(emptyPoints, 100);
            }
            // Not every cell is empty: the cloud is there.
            EXPECT_LT(e.emptyShare(), 1.0);
        }
}

TEST(ReferenceRenderer, SkippingEmptySpaceChangesNothingButTheWork)
{
    SmallCloud c = smallCloud(LightModel::CONE);
    osg::ref_ptr<CloudVolume> nonUniform =
        testscenes::withGrid(*c.volume, testscenes::withNonUniformLevels(c.volume->getGrid(), 2000.0));
    LightResult nl = computeLight(*nonUniform, osg::Vec3d(0.5, 0.3, 0.6), LightModel());
    ASSERT_TRUE(nl.error.empty()) << nl.error;
    for (int grid = 0; grid < 2; ++grid)
    {
        const CloudVolume& volume = grid ? *nonUniform : *c.volume;
        const LightVolume& light = grid ? *nl.light : *c.light;
        for (double stepCells : {0.0, 0.2})
            for (bool jitter : {false, true})
            {
                RenderSettings s = settings(96, jitter);
                s.ambient = 0.1;
                s.stepCells = stepCells;
                s.skipBlock = 2;
                osg::ref_ptr<ReferenceRenderer> plain = new ReferenceRenderer(volume, light, s);
                s.skipEmpty = true;
                osg::ref_ptr<ReferenceRenderer> skipping = new ReferenceRenderer(volume, light, s);
                ASSERT_TRUE(skipping->valid()) << skipping->getError();
                ASSERT_GT(skipping->getEmptySpaceGrid().emptyShare(), 0.0);
                const RenderedImage a = plain->render(c.camera), b = skipping->render(c.camera);
                ASSERT_EQ(a.radiance.size(), b.radiance.size());
                EXPECT_EQ(
                    0, std::memcmp(a.radiance.data(), b.radiance.data(), a.radiance.size() * sizeof(float)))
                    << "grid " << grid << ", stepCells " << stepCells << ", jitter " << jitter;
                EXPECT_EQ(0, std::memcmp(a.alpha.data(), b.alpha.data(), a.alpha.size() * sizeof(float)));
                long stepsPlain = 0, stepsSkipping = 0;
                for (int y = 0; y < c.camera.height; ++y)
                    for (int x = 0; x < c.camera.width; ++x)
                    {
                        const osg::Vec3d d = c.camera.rayDirection(x, y);
                        stepsPlain += plain->marchRay(c.camera.eye, d, plain->pixelOffset(x, y)).steps;
                        stepsSkipping +=
                            skipping->marchRay(c.camera.eye, d, skipping->pixelOffset(x, y)).steps;
                    }
                EXPECT_LT(double(stepsSkipping), 0.9 * double(stepsPlain))
                    << "skipping should save samples: " << stepsSkipping << " of " << stepsPlain;
            }
    }
}

TEST(ReferenceRenderer, AnOpaqueSurfaceEndsTheRay)
{
    // A homogeneous box crossed along x: a surface at distance d ends the ray there, so the alpha
    // is that of the path inside the box up to d; a surface in front of the box hides it.
    osg::ref_ptr<CloudVolume> v = homogeneous(10, 10, 10, 100.0, 0.002f, 1.0f);
    osg::ref_ptr<LightVolume> light = uniformLight(v->getGrid(), 0.7f, kSun);
    osg::ref_ptr<ReferenceRenderer> r = new ReferenceRenderer(*v, *light, settings(64));
    const osg::Vec3d eye(-50.0, 450.0, 450.0), dir(1.0, 0.0, 0.0);
    for (double d : {550.0, 300.0, 50.0 + 1e-9})
    {
        const ViewRayResult ray = r->marchRay(eye, dir, 0.5, d);
        EXPECT_NEAR(ray.alpha, 1.0 - std::exp(-double(0.002f) * (d - 50.0)), 1e-12) << d;
    }
    EXPECT_FALSE(r->marchRay(eye, dir, 0.5, 40.0).hit);
    EXPECT_EQ(r->marchRay(eye, dir, 0.5, 40.0).alpha, 0.0);
    // Per pixel through render(): a size mismatch is refused.
    ReferenceCamera cam;
    cam.eye = eye;
    cam.center = eye + dir;
    cam.width = 4;
    cam.height = 3;
    std::vector<double> wrong(5, 1.0);
    EXPECT_NE(r->render(cam, &wrong).error.find("sceneDistance"), std::string::npos);
    std::vector<double> half(12, std::numeric_limits<double>::infinity());
    for (int x = 0; x < 2; ++x)
        for (int y = 0; y < 3; ++y)
            half[std::size_t(y) * 4 + std::size_t(x)] = 20.0;
    const RenderedImage image = r->render(cam, &half);
    ASSERT_TRUE(image.error.empty()) << image.error;
    for (int y = 0; y < 3; ++y)
    {
        EXPECT_EQ(image.alpha[std::size_t(y) * 4], 0.0f);
        EXPECT_GT(image.alpha[std::size_t(y) * 4 + 3], 0.8f);
    }
}

TEST(ReferenceRenderer, TightBoundsHoldTheCloudAndShortenTheRays)
{
    // occupiedBox: every point outside it samples sigma = 0 (random points of the grid's box).
    SmallCloud c = smallCloud(LightModel::CONE);
    const VolumeGrid& g = c.volume->getGrid();
    const osg::BoundingBoxd occupied = occupiedBox(*c.volume);
    ASSERT_TRUE(occupied.valid());
    const osg::BoundingBoxd full = g.bounds();
    const osg::Vec3d corner = g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.front());
    EXPECT_GT(occupied.zMin(), 0.0) << "the cloud base is above the grid's floor";
    const GridSampler sampler(g);
    Pcg32 rng(5);
    int outside = 0;
    for (int n = 0; n < 20000; ++n)
    {
        const osg::Vec3d p(full.xMin() + (full.xMax() - full.xMin()) * double(rng.nextFloat()),
                           full.yMin() + (full.yMax() - full.yMin()) * double(rng.nextFloat()),
                           full.zMin() + (full.zMax() - full.zMin()) * double(rng.nextFloat()));
        if (occupied.contains(p - corner))
            continue;
        ++outside;
        ASSERT_EQ(sampler.sample(c.volume->getExtinction().data(), p), 0.0f)
            << p.x() << " " << p.y() << " " << p.z();
    }
    EXPECT_GT(outside, 1000);

    // The image: the same cloud, with fewer samples (the steps cover the occupied part only).
    RenderSettings s = settings(96);
    s.ambient = 0.1;
    s.stepCells = 0.5;
    osg::ref_ptr<ReferenceRenderer> loose = new ReferenceRenderer(*c.volume, *c.light, s);
    s.tightBounds = true;
    osg::ref_ptr<ReferenceRenderer> tight = new ReferenceRenderer(*c.volume, *c.light, s);
    const RenderedImage a = loose->render(c.camera), b = tight->render(c.camera);
    double diff = 0.0, sum = 0.0;
    long stepsLoose = 0, stepsTight = 0;
    for (int y = 0; y < c.camera.height; ++y)
        for (int x = 0; x < c.camera.width; ++x)
        {
            const std::size_t k = std::size_t(y) * std::size_t(c.camera.width) + std::size_t(x);
            diff += std::abs(double(a.radiance[k]) - double(b.radiance[k]));
            sum += double(a.radiance[k]);
            const osg::Vec3d d = c.camera.rayDirection(x, y);
            stepsLoose += loose->marchRay(c.camera.eye, d).steps;
            stepsTight += tight->marchRay(c.camera.eye, d).steps;
        }
    ASSERT_GT(sum, 0.0);
    EXPECT_LT(diff / sum, 0.02) << "tight bounds only move the sample lattice";
    EXPECT_LT(stepsTight, stepsLoose);

    // A volume with no extinction: nothing is occupied, every ray misses.
    osg::ref_ptr<CloudVolume> clear = homogeneous(4, 4, 4, 100.0, 0.0f, 1.0f);
    EXPECT_FALSE(occupiedBox(*clear).valid());
    osg::ref_ptr<LightVolume> light = uniformLight(clear->getGrid(), 0.5f, kSun);
    osg::ref_ptr<ReferenceRenderer> none = new ReferenceRenderer(*clear, *light, s);
    EXPECT_FALSE(none->marchRay(osg::Vec3d(-10.0, 200.0, 200.0), osg::Vec3d(1.0, 0.0, 0.0)).hit);
}
