// CloudNode against its golden images (tests/golden/), drawn headless.
#include "support/CloudNodeHarness.h"

namespace
{
// Golden images: the node's 8-bit frame over a sky, paper preset (default view pass, jitter on),
// held to a PNG in tests/golden/. They catch any change of what a user sees, beyond what the
// parity tests (float, CPU reference) pin down: the composite over a background, the terrain's
// occlusion, the preset's effects. OSGCLOUDS_UPDATE_GOLDEN=1 rewrites them (after a deliberate
// change; look at them before committing).
const int kGoldenWidth = 96;
const int kGoldenHeight = 72;

struct GoldenTolerance
{
    double meanLevels; // mean |difference| over all channels, 8-bit levels
    int maxLevels;     // largest |difference| of any channel
};

// A ridge of terrain: an opaque, shaded wall of quads along x at y = y0 rising to height top,
// drawn with lighting off and its own colours.
osg::ref_ptr<osg::Geometry> makeRidge(double y0, double top)
{
    osg::ref_ptr<osg::Geometry> g = new osg::Geometry;
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    osg::ref_ptr<osg::Vec4Array> c = new osg::Vec4Array;
    const int n = 24;
    for (int i = 0; i <= n; ++i)
    {
        const double x = -9000.0 + 18000.0 * i / n;
        const double h = top * (0.75 + 0.25 * std::sin(0.9 * i));
        v->push_back(osg::Vec3(float(x), float(y0), 0.0f));
        v->push_back(osg::Vec3(float(x), float(y0 + 300.0 * std::cos(0.7 * i)), float(h)));
        c->push_back(osg::Vec4(0.25f, 0.32f, 0.18f, 1.0f));
        c->push_back(osg::Vec4(0.42f, 0.45f, 0.33f, 1.0f));
    }
    g->setVertexArray(v.get());
    g->setColorArray(c.get(), osg::Array::BIND_PER_VERTEX);
    g->addPrimitiveSet(new osg::DrawArrays(GL_TRIANGLE_STRIP, 0, GLsizei(v->size())));
    g->getOrCreateStateSet()->setMode(GL_LIGHTING, osg::StateAttribute::OFF);
    g->getOrCreateStateSet()->setMode(GL_CULL_FACE, osg::StateAttribute::OFF);
    return g;
}

void expectGolden(const std::string& name, const ReferenceCamera& camera, osg::Node* extra,
                  const GoldenTolerance& tolerance, const std::string& preset = "paper", double detail = 0.0)
{
    SCOPED_TRACE(name);
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    CloudMode mode;
    ASSERT_TRUE(CloudMode::preset(preset, mode));
    // Sub-grid detail: a 3 km tile, features from 190 m, over the small cloud's 160 m cells.
    mode.renderSettings.detailStrength = detail;
    mode.renderSettings.detailScale = 3000.0;
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    node->setMode(mode);
    osg::ref_ptr<osg::Group> root = new osg::Group;
    if (extra)
        root->addChild(extra);
    root->addChild(node.get());

    HeadlessViewer::Settings s;
    s.width = camera.width;
    s.height = camera.height;
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(s);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    osg::Camera* c = harness->getCamera();
    c->setClearColor(osg::Vec4(0.36f, 0.52f, 0.78f, 1.0f));
    c->setProjectionMatrix(
        osg::Matrixd::perspective(camera.fovyDeg, double(camera.width) / double(camera.height), 10.0, 5e4));
    c->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
    c->setViewMatrix(osg::Matrixd::lookAt(camera.eye, camera.center, camera.up));
    harness->setSceneData(root.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << "no light within the time limit";
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    osg::ref_ptr<osg::Image> frame = harness->readRGBA8();
    ASSERT_TRUE(frame.valid());

    // The frame must show cloud: many pixels away from the plain sky.
    int cloudy = 0;
    for (int y = 0; y < frame->t(); ++y)
        for (int x = 0; x < frame->s(); ++x)
        {
            const unsigned char* p = frame->data(x, y);
            cloudy += std::abs(int(p[2]) - int(0.78f * 255.0f + 0.5f)) > 8 ? 1 : 0;
        }
    EXPECT_GT(cloudy, frame->s() * frame->t() / 10) << "the frame shows (almost) no cloud";

    const std::string path = std::string(OSGCLOUDS_TEST_SOURCE_DIR) + "/golden/cloudnode_" + name + ".png";
    if (std::getenv("OSGCLOUDS_UPDATE_GOLDEN"))
    {
        std::string error;
        ASSERT_TRUE(HeadlessViewer::writeImage(*frame, path, &error)) << error;
        std::printf("[ golden   ] wrote %s\n", path.c_str());
        return;
    }
    osg::ref_ptr<osg::Image> golden = osgDB::readImageFile(path);
    ASSERT_TRUE(golden.valid()) << "no golden image " << path << " (OSGCLOUDS_UPDATE_GOLDEN=1 writes it)";
    ASSERT_EQ(golden->s(), frame->s());
    ASSERT_EQ(golden->t(), frame->t());
    const int channels = osg::Image::computeNumComponents(golden->getPixelFormat());
    ASSERT_GE(channels, 3);
    double sum = 0.0;
    int worst = 0;
    for (int y = 0; y < frame->t(); ++y)
        for (int x = 0; x < frame->s(); ++x)
        {
            const unsigned char* a = frame->data(x, y);
            const unsigned char* b = golden->data(x, y);
            for (int k = 0; k < 3; ++k)
            {
                const int d = std::abs(int(a[k]) - int(b[k]));
                sum += d;
                worst = std::max(worst, d);
            }
        }
    const double mean = sum / (3.0 * frame->s() * frame->t());
    std::printf("[ golden   ] %s: mean |diff| %.3f levels, max %d (limits %.2f, %d)\n", name.c_str(), mean,
                worst, tolerance.meanLevels, tolerance.maxLevels);
    EXPECT_LE(mean, tolerance.meanLevels);
    EXPECT_LE(worst, tolerance.maxLevels);
}

ReferenceCamera goldenCamera()
{
    ReferenceCamera c = testscenes::outsideCamera(kGoldenWidth, kGoldenHeight);
    return c;
}
} // namespace

// The limits: the same build on the same Mesa reproduces the frame exactly (measured 0 levels);
// mean 0.5 and max 6 levels leave room for another LLVM's exp and filter rounding, while a real
// change of the view pass (a phase sign, a light shifted half a cell, a lost occlusion) moves
// the mean by several levels.
const GoldenTolerance kGoldenTolerance = {0.5, 6};

TEST(CloudNodeGolden, Outside)
{
    expectGolden("outside", goldenCamera(), nullptr, kGoldenTolerance);
}

// The default preset: its scattered light (the photons of each relight, the same every time) is
// in the frame, so the tops are bright where the paper's stay dark.
TEST(CloudNodeGolden, DefaultPresetOutside)
{
    expectGolden("default_outside", goldenCamera(), nullptr, kGoldenTolerance, "default");
}

TEST(CloudNodeGolden, DefaultPresetFromAbove)
{
    ReferenceCamera c = goldenCamera();
    c.eye = osg::Vec3d(-1500.0, -2500.0, 4000.0);
    c.center = osg::Vec3d(0.0, 0.0, 900.0);
    expectGolden("default_above", c, nullptr, kGoldenTolerance, "default");
}

TEST(CloudNodeGolden, InsideTheCloud)
{
    ReferenceCamera c = goldenCamera();
    c.eye = osg::Vec3d(0.0, -1000.0, 900.0);
    c.center = osg::Vec3d(200.0, 3000.0, 1000.0);
    expectGolden("inside", c, nullptr, kGoldenTolerance);
}

TEST(CloudNodeGolden, UnderTheBaseLookingUp)
{
    ReferenceCamera c = goldenCamera();
    c.eye = osg::Vec3d(-300.0, -600.0, 120.0); // the base is at 300 m
    c.center = osg::Vec3d(0.0, 400.0, 1600.0);
    c.fovyDeg = 60.0;
    expectGolden("below", c, nullptr, kGoldenTolerance);
}

// The sub-grid detail at full strength in the default preset: outside, inside, under the base.
TEST(CloudNodeGolden, DetailOutside)
{
    expectGolden("detail_outside", goldenCamera(), nullptr, kGoldenTolerance, "default", 1.0);
}

TEST(CloudNodeGolden, DetailInsideTheCloud)
{
    ReferenceCamera c = goldenCamera();
    c.eye = osg::Vec3d(0.0, -1000.0, 900.0);
    c.center = osg::Vec3d(200.0, 3000.0, 1000.0);
    expectGolden("detail_inside", c, nullptr, kGoldenTolerance, "default", 1.0);
}

TEST(CloudNodeGolden, DetailUnderTheBaseLookingUp)
{
    ReferenceCamera c = goldenCamera();
    c.eye = osg::Vec3d(-300.0, -600.0, 120.0);
    c.center = osg::Vec3d(0.0, 400.0, 1600.0);
    c.fovyDeg = 60.0;
    expectGolden("detail_below", c, nullptr, kGoldenTolerance, "default", 1.0);
}

TEST(CloudNodeGolden, TerrainOccludingHalfTheCloud)
{
    // A ridge 1.5 km in front of the camera hides the cloud's lower half; the ridge is part of
    // the golden frame, so a lost occlusion (clouds drawn over it) fails as surely as a changed
    // cloud.
    ReferenceCamera c = goldenCamera();
    osg::ref_ptr<osg::Geometry> ridge = makeRidge(-2300.0, 820.0);
    expectGolden("terrain", c, ridge.get(), kGoldenTolerance);
}
