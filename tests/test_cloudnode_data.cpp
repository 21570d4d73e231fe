// CloudNode on the real input files (WRF, OpenVDB), on a framebuffer without depth, and its
// visibility query against the path tracer while rendering runs.
#include "support/CloudNodeHarness.h"

namespace
{
// A real file's volume through the node in the default mode, seen from the box's centre plus
// eyeOffset (in units of the box's size): lit, drawn, written as PNG (in the build's test
// directory), no NaN pixel, no GL error, at least minCloudy pixels with alpha above alphaMin, and
// at CPU parity.
void drawRealVolume(const CloudVolume& volume, const osg::Vec3d& eyeOffset, float alphaMin, int minCloudy,
                    const std::string& png, const std::string& what)
{
    const osg::BoundingBoxd box = volume.getGrid().bounds();
    ReferenceCamera camera;
    camera.width = 160;
    camera.height = 120;
    camera.fovyDeg = 50.0;
    camera.center = box.center();
    camera.eye = box.center() + osg::Vec3d(eyeOffset.x() * (box.xMax() - box.xMin()),
                                           eyeOffset.y() * (box.yMax() - box.yMin()),
                                           eyeOffset.z() * (box.zMax() - box.zMin()));
    osg::ref_ptr<CloudNode> node = makeNode(&volume, kSun);
    CloudMode mode;
    ASSERT_TRUE(CloudMode::preset("default", mode));
    node->setMode(mode);
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const Frame f = readFrame(*harness);
    EXPECT_TRUE(f.finite);
    int cloudy = 0;
    for (float a : f.alpha)
        cloudy += a > alphaMin ? 1 : 0;
    EXPECT_GT(cloudy, minCloudy) << what << ": the cloud should show";
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    EXPECT_TRUE(harness->writePNG(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + png));
    expectParity(*harness, *node, camera, what);
}
} // namespace

TEST(CloudNode, DrawsTheRealWrfFileHeadless)
{
    // The WRF V3.3.1 sample (tests/data), from above and to the south.
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> volume = readWrf(wrf, WrfOptions(), report, error);
    ASSERT_TRUE(volume.valid()) << "the WRF sample (tests/data): " << error;
    drawRealVolume(*volume, osg::Vec3d(0.2, -1.1, 1.5), 0.05f, 100, "cloudnode_wrf.png",
                   "CloudNode, the WRF sample");
}

TEST(CloudNode, DrawsDisneysCloudHeadless)
{
    // Disney's cloud in OpenVDB (tests/data), at half resolution, from the side.
    const std::string vdb = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wdas_cloud_sixteenth.vdb";
    VdbOptions o;
    o.downsample = 2;
    VdbReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> volume = readVdb(vdb, o, report, error);
    ASSERT_TRUE(volume.valid()) << "Disney's cloud (tests/data): " << error;
    drawRealVolume(*volume, osg::Vec3d(0.3, -1.6, 0.4), 0.5f, 1000, "cloudnode_vdb.png",
                   "CloudNode, Disney's cloud");
}

TEST(CloudNode, AFramebufferWithoutDepthStillDrawsTheClouds)
{
    // No depth buffer: nothing to copy, so the scene depth is the far plane everywhere: no GL
    // error, and the frame is the CPU reference's.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera, 0);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(node.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << "no light within the time limit";
    const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
    EXPECT_EQ(defines.count("CLOUDS_SCENE_DEPTH"), 1u);
    expectParity(*harness, *node, camera, "CloudNode, no depth buffer");
}

TEST(CloudNode, TheVisibilityQueryAgreesWithThePathTracerWhileRenderingRuns)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    // Segments into the cloud, horizontal, slant and vertical, cut where the transmittance is
    // between 0.1 and 0.95 (where 1 % is a demanding bound), and one in clear air.
    std::vector<std::pair<osg::Vec3d, osg::Vec3d>> segments;
    const std::vector<std::pair<osg::Vec3d, osg::Vec3d>> rays = {
        {osg::Vec3d(-1600, 0, 900), osg::Vec3d(1, 0, 0)},
        {osg::Vec3d(-1200, -1200, 100), osg::Vec3d(0.6, 0.55, 0.45)},
        {osg::Vec3d(100, 200, -100), osg::Vec3d(0, 0, 1)},
        {osg::Vec3d(1500, 300, 1200), osg::Vec3d(-0.7, 0.1, -0.2)}};
    for (const auto& r : rays)
    {
        osg::Vec3d d = r.second;
        d.normalize();
        for (double len = 50.0; len < 5000.0; len *= 1.15)
        {
            const double t = node->transmittance(r.first, r.first + d * len);
            if (t < 0.95 && t > 0.1)
            {
                segments.push_back({r.first, r.first + d * len});
                break;
            }
        }
    }
    ASSERT_GE(segments.size(), 3u) << "segments through partial cloud";
    segments.push_back({osg::Vec3d(-5000, -5000, 900), osg::Vec3d(-4000, -5000, 900)});
    std::vector<double> expected;
    PathTracerSettings pt;
    pt.paths = 1000000;
    for (const auto& s : segments)
    {
        const double query = node->transmittance(s.first, s.second);
        const TransmittanceEstimate mc = traceTransmittance(*volume, s.first, s.second, pt);
        ASSERT_TRUE(mc.error.empty()) << mc.error;
        // Within 1 %; the tracer's own noise is well below that (se about 0.05 % here).
        EXPECT_LT(mc.se, 0.002 * std::max(mc.T, 0.1));
        EXPECT_NEAR(query, mc.T, 0.01 * mc.T)
            << "query " << query << ", path tracer " << mc.T << " +- " << mc.se;
        expected.push_back(query);
    }
    EXPECT_EQ(expected.back(), 1.0);
    // "In cloud": the extinction at a point of the drawn volume.
    int i, j, k;
    ASSERT_TRUE(volume->cellAt(osg::Vec3d(0, 0, 900), i, j, k));
    EXPECT_EQ(node->extinctionAt(osg::Vec3d(0, 0, 900)), double(volume->extinction(i, j, k)));
    EXPECT_EQ(node->extinctionAt(osg::Vec3d(0, 0, 50000)), 0.0);

    // From another thread while frames render and the sun moves: the same answers.
    std::atomic<bool> stop(false);
    std::atomic<int> wrong(0), asked(0);
    std::thread host(
        [&]
        {
            while (!stop.load())
            {
                for (std::size_t s = 0; s < segments.size(); ++s)
                    if (node->transmittance(segments[s].first, segments[s].second) != expected[s])
                        ++wrong;
                ++asked;
            }
        });
    for (int f = 0; f < 30; ++f)
    {
        node->setSunDirection(osg::Vec3d(0.5, 0.3 + 0.01 * f, 0.6));
        ASSERT_TRUE(harness->renderFrame());
    }
    stop.store(true);
    host.join();
    EXPECT_GT(asked.load(), 0);
    EXPECT_EQ(wrong.load(), 0);
}
