// The headless OSMesa harness (demo/headless/HeadlessViewer.h): context and version, pixels read
// back at known positions in 8 bits and float, GL error counting, frame timing, PNG output,
// harnesses in sequence and side by side, and clear errors for what cannot work.
//
// This executable links osgclouds_headless first: libOSMesa, never libGL (the link trap in
// shared/docs/DESIGN.md); the HeadlessLinkOrder test checks its NEEDED list.
#include <headless/HeadlessViewer.h>

#include <osg/Geode>
#include <osg/Geometry>
#include <osg/Program>
#include <osg/ShapeDrawable>
#include <osg/Texture2D>
#include <osgDB/ReadFile>

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstring>
#include <iostream>
#include <string>
#include <vector>

using headless::FrameStats;
using headless::HeadlessViewer;

namespace
{
// Colours that are exact multiples of 1/255, so the expected bytes carry no rounding question.
const osg::Vec4 kClear(51.0f / 255.0f, 102.0f / 255.0f, 153.0f / 255.0f, 1.0f);
const osg::Vec4 kBox(1.0f, 204.0f / 255.0f, 0.0f, 1.0f);
const osg::Vec4 kMarker(0.0f, 1.0f, 0.0f, 1.0f);
// What the shader writes: values no 8-bit buffer can hold, one above 1.
const osg::Vec4 kShaderValue(0.123456f, 0.654321f, 1.5f, 1.0f);

HeadlessViewer::Settings settings(int width, int height, GLenum colorType = GL_UNSIGNED_BYTE)
{
    HeadlessViewer::Settings s;
    s.width = width;
    s.height = height;
    s.colorType = colorType;
    return s;
}

// Looks along +y at the x-z plane; the orthographic window [-1, 1]^2 maps world x to columns
// and world z to rows (row 0 at the bottom), so a point (x, 0, z) lands on pixel
// ((x + 1) / 2 * width, (z + 1) / 2 * height).
void setFixedCamera(osg::Camera* camera, const osg::Vec4& clear)
{
    camera->setClearColor(clear);
    camera->setViewMatrixAsLookAt(osg::Vec3(0.0f, -5.0f, 0.0f), osg::Vec3(), osg::Vec3(0.0f, 0.0f, 1.0f));
    camera->setProjectionMatrixAsOrtho(-1.0, 1.0, -1.0, 1.0, 1.0, 10.0);
    camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
}

// An unlit unit box in the middle, [-0.5, 0.5]^3, and a small marker box in the top right
// corner, [0.65, 0.85] in x and z: the marker tells whether row 0 is the bottom of the frame.
osg::ref_ptr<osg::Node> makeBoxScene()
{
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    osg::ref_ptr<osg::ShapeDrawable> box = new osg::ShapeDrawable(new osg::Box(osg::Vec3(), 1.0f));
    box->setColor(kBox);
    geode->addDrawable(box.get());
    osg::ref_ptr<osg::ShapeDrawable> marker =
        new osg::ShapeDrawable(new osg::Box(osg::Vec3(0.75f, 0.0f, 0.75f), 0.2f));
    marker->setColor(kMarker);
    geode->addDrawable(marker.get());
    geode->getOrCreateStateSet()->setMode(GL_LIGHTING, osg::StateAttribute::OFF);
    return geode;
}

// A quad over the whole orthographic window whose fragment shader writes kShaderValue.
osg::ref_ptr<osg::Node> makeShaderScene()
{
    osg::ref_ptr<osg::Geometry> quad = osg::createTexturedQuadGeometry(
        osg::Vec3(-1.0f, 0.0f, -1.0f), osg::Vec3(2.0f, 0.0f, 0.0f), osg::Vec3(0.0f, 0.0f, 2.0f));
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    geode->addDrawable(quad.get());

    osg::ref_ptr<osg::Program> program = new osg::Program;
    program->addShader(new osg::Shader(osg::Shader::VERTEX,
                                       "#version 330 compatibility\n"
                                       "void main()\n"
                                       "{\n"
                                       "    gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex;\n"
                                       "}\n"));
    char fragment[256];
    std::snprintf(fragment, sizeof(fragment),
                  "#version 330 compatibility\n"
                  "out vec4 fragColor;\n"
                  "void main()\n"
                  "{\n"
                  "    fragColor = vec4(%.6f, %.6f, %.6f, %.6f);\n"
                  "}\n",
                  kShaderValue.r(), kShaderValue.g(), kShaderValue.b(), kShaderValue.a());
    program->addShader(new osg::Shader(osg::Shader::FRAGMENT, fragment));
    geode->getOrCreateStateSet()->setAttributeAndModes(program.get());
    return geode;
}

osg::Vec4 pixel8(const osg::Image& image, int x, int y)
{
    const unsigned char* p = image.data(x, y);
    return osg::Vec4(p[0], p[1], p[2], p[3]) / 255.0f;
}

osg::Vec4 pixelFloat(const osg::Image& image, int x, int y)
{
    const float* p = reinterpret_cast<const float*>(image.data(x, y));
    return osg::Vec4(p[0], p[1], p[2], p[3]);
}

// Every channel within tolerance of the expected one.
::testing::AssertionResult nearColour(const osg::Vec4& actual, const osg::Vec4& expected, float tolerance)
{
    for (int c = 0; c < 4; ++c)
    {
        if (!(std::fabs(actual[c] - expected[c]) <= tolerance))
        {
            return ::testing::AssertionFailure()
                   << "(" << actual[0] << ", " << actual[1] << ", " << actual[2] << ", " << actual[3]
                   << ") is not within " << tolerance << " of (" << expected[0] << ", " << expected[1] << ", "
                   << expected[2] << ", " << expected[3] << ")";
        }
    }
    return ::testing::AssertionSuccess();
}

const float kByteStep = 1.0f / 255.0f;

osg::ref_ptr<HeadlessViewer> makeBoxHarness(int width, int height, GLenum colorType = GL_UNSIGNED_BYTE,
                                            const osg::Vec4& clear = kClear)
{
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(width, height, colorType));
    if (harness->valid())
    {
        setFixedCamera(harness->getCamera(), clear);
        harness->setSceneData(makeBoxScene().get());
    }
    return harness;
}

// The box scene's known pixels in a 64x64 frame: clear colour in the corners, the box in the
// middle and a little inside its edges, clear just outside them, the marker top right only.
void expectBoxScene(const osg::Image& image, bool floatImage, const osg::Vec4& clear = kClear)
{
    auto at = [&](int x, int y) { return floatImage ? pixelFloat(image, x, y) : pixel8(image, x, y); };
    ASSERT_EQ(image.s(), 64);
    ASSERT_EQ(image.t(), 64);
    EXPECT_TRUE(nearColour(at(2, 2), clear, kByteStep)) << "bottom left corner";
    EXPECT_TRUE(nearColour(at(61, 2), clear, kByteStep)) << "bottom right corner";
    EXPECT_TRUE(nearColour(at(2, 61), clear, kByteStep)) << "top left corner";
    EXPECT_TRUE(nearColour(at(32, 32), kBox, kByteStep)) << "centre";
    EXPECT_TRUE(nearColour(at(17, 32), kBox, kByteStep)) << "inside the box's left edge";
    EXPECT_TRUE(nearColour(at(46, 46), kBox, kByteStep)) << "inside the box's top right corner";
    EXPECT_TRUE(nearColour(at(14, 32), clear, kByteStep)) << "outside the box's left edge";
    EXPECT_TRUE(nearColour(at(32, 50), clear, kByteStep)) << "above the box";
    EXPECT_TRUE(nearColour(at(56, 56), kMarker, kByteStep)) << "marker, top right (row 0 is the bottom)";
    EXPECT_TRUE(nearColour(at(56, 7), clear, kByteStep)) << "bottom right, where a flipped marker would be";
}

void expectFinite(const FrameStats& s)
{
    EXPECT_TRUE(std::isfinite(s.minMs));
    EXPECT_TRUE(std::isfinite(s.medianMs));
    EXPECT_TRUE(std::isfinite(s.p95Ms));
    EXPECT_TRUE(std::isfinite(s.maxMs));
    EXPECT_TRUE(std::isfinite(s.meanMs));
}
} // namespace

TEST(Headless, ContextIsCompatibilityProfileOfAtLeast33)
{
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(32, 32));
    ASSERT_TRUE(harness->valid()) << harness->getError();
    std::cout << "GL_VERSION: " << harness->getGLVersion() << "\nGL_RENDERER: " << harness->getGLRenderer()
              << "\nGL entry points from: " << harness->getGLLibrary() << std::endl;
    EXPECT_TRUE(harness->getGLMajor() > 3 || (harness->getGLMajor() == 3 && harness->getGLMinor() >= 3))
        << harness->getGLVersion();
    EXPECT_TRUE(harness->isCompatibilityProfile()) << harness->getGLVersion();
    EXPECT_NE(harness->getGLVersion().find("Compatibility"), std::string::npos) << harness->getGLVersion();
    EXPECT_FALSE(harness->usedFallbackVersion()) << "4.5 was asked for and Mesa 22 has it";
    // The link trap's symptom would be gl* resolving to libGL (libglvnd), where they do nothing.
    EXPECT_NE(harness->getGLLibrary().find("libOSMesa"), std::string::npos) << harness->getGLLibrary();
}

TEST(Headless, RendersTheBoxOverTheClearColourIn8Bits)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readRGBA8();
    ASSERT_TRUE(image.valid());
    EXPECT_EQ(image->getPixelFormat(), GLenum(GL_RGBA));
    EXPECT_EQ(image->getDataType(), GLenum(GL_UNSIGNED_BYTE));
    expectBoxScene(*image, false);
    // Exact bytes where the colour is a multiple of 1/255.
    const unsigned char* centre = image->data(32, 32);
    EXPECT_EQ(int(centre[0]), 255);
    EXPECT_EQ(int(centre[1]), 204);
    EXPECT_EQ(int(centre[2]), 0);
    const unsigned char* corner = image->data(0, 0);
    EXPECT_EQ(int(corner[0]), 51);
    EXPECT_EQ(int(corner[1]), 102);
    EXPECT_EQ(int(corner[2]), 153);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(Headless, RendersTheBoxInAFloatBuffer)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64, GL_FLOAT);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readFloat();
    ASSERT_TRUE(image.valid());
    EXPECT_EQ(image->getDataType(), GLenum(GL_FLOAT));
    expectBoxScene(*image, true);
    // The 8-bit readback of a float buffer rounds the same frame.
    osg::ref_ptr<osg::Image> bytes = harness->readRGBA8();
    ASSERT_TRUE(bytes.valid());
    expectBoxScene(*bytes, false);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(Headless, FloatBufferKeepsUnquantisedShaderValues)
{
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(16, 16, GL_FLOAT));
    ASSERT_TRUE(harness->valid()) << harness->getError();
    setFixedCamera(harness->getCamera(), kClear);
    harness->setSceneData(makeShaderScene().get());
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readFloat();
    ASSERT_TRUE(image.valid());
    for (int y = 0; y < 16; y += 5)
    {
        for (int x = 0; x < 16; x += 5)
        {
            const osg::Vec4 p = pixelFloat(*image, x, y);
            EXPECT_NEAR(p.r(), kShaderValue.r(), 1e-6) << "pixel " << x << "," << y;
            EXPECT_NEAR(p.g(), kShaderValue.g(), 1e-6) << "pixel " << x << "," << y;
            // Unclamped: a float colour buffer keeps values above 1 (GL_CLAMP_FRAGMENT_COLOR is
            // GL_FIXED_ONLY by default).
            EXPECT_NEAR(p.b(), kShaderValue.b(), 1e-6) << "pixel " << x << "," << y;
            EXPECT_NEAR(p.a(), kShaderValue.a(), 1e-6) << "pixel " << x << "," << y;
        }
    }
    // Not a multiple of 1/255: 0.123456 * 255 = 31.48.
    const float r255 = pixelFloat(*image, 8, 8).r() * 255.0f;
    EXPECT_GT(std::fabs(r255 - std::round(r255)), 0.1f) << "quantised to " << r255 << "/255";
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(Headless, FloatBufferKeepsAClearColourOutsideZeroToOne)
{
    const osg::Vec4 clear(-0.25f, 2.0f, 0.5f, 1.0f);
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64, GL_FLOAT, clear);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readFloat();
    ASSERT_TRUE(image.valid());
    EXPECT_TRUE(nearColour(pixelFloat(*image, 2, 2), clear, 1e-6f));
    EXPECT_TRUE(nearColour(pixelFloat(*image, 32, 32), kBox, 1e-6f));
}

TEST(Headless, FloatReadbackOfAByteBufferIsQuantised)
{
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(16, 16, GL_UNSIGNED_BYTE));
    ASSERT_TRUE(harness->valid()) << harness->getError();
    setFixedCamera(harness->getCamera(), kClear);
    harness->setSceneData(makeShaderScene().get());
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readFloat();
    ASSERT_TRUE(image.valid());
    const osg::Vec4 p = pixelFloat(*image, 8, 8);
    // 0.123456 is stored as 31/255 and 1.5 is clamped to 1: why float checks need GL_FLOAT.
    EXPECT_NEAR(p.r(), 31.0f / 255.0f, 1e-6);
    EXPECT_NEAR(p.g(), 167.0f / 255.0f, 1e-6);
    EXPECT_NEAR(p.b(), 1.0f, 1e-6);
}

TEST(Headless, NoGLErrorsOverManyFrames)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    for (int i = 0; i < 10; ++i)
        ASSERT_TRUE(harness->renderFrame());
    ASSERT_TRUE(harness->readRGBA8().valid());
    ASSERT_TRUE(harness->readFloat().valid());
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    EXPECT_TRUE(harness->getFirstGLError().empty());
}

namespace
{
// Raises GL_INVALID_ENUM once per frame: glEnable of a capability that does not exist.
struct RaiseInvalidEnum : public osg::Camera::DrawCallback
{
    void operator()(osg::RenderInfo&) const override { glEnable(0x1234); }
};
} // namespace

TEST(Headless, CountsGLErrorsRaisedDuringAFrame)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(32, 32);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(harness->getGLErrorCount(), 0u);

    harness->getCamera()->setFinalDrawCallback(new RaiseInvalidEnum);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(harness->getGLErrorCount(), 1u);
    EXPECT_EQ(harness->getFirstGLError(), "GL_INVALID_ENUM (0x0500) after frame 2");

    FrameStats stats = harness->timeFrames(2, 3);
    EXPECT_EQ(stats.glErrors, 3u) << "one per timed frame, warm-up frames not counted";
    EXPECT_EQ(stats.firstGLError, "GL_INVALID_ENUM (0x0500) after frame 5");
    EXPECT_EQ(harness->getGLErrorCount(), 6u);

    harness->resetGLErrors();
    harness->getCamera()->setFinalDrawCallback(nullptr);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(Headless, FrameStatsAreFiniteAndOrdered)
{
    // 640x480, the size the bench renders at, in both colour buffers.
    for (GLenum type : {GLenum(GL_UNSIGNED_BYTE), GLenum(GL_FLOAT)})
    {
        osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(640, 480, type);
        ASSERT_TRUE(harness->valid()) << harness->getError();
        FrameStats s = harness->timeFrames(5, 30);
        std::cout << (type == GL_FLOAT ? "RGBA32F" : "RGBA8") << " 640x480 box, 30 frames after 5: median "
                  << s.medianMs << " ms, p95 " << s.p95Ms << " ms, max " << s.maxMs << " ms, min " << s.minMs
                  << " ms, mean " << s.meanMs << " ms" << std::endl;
        EXPECT_EQ(s.warmupFrames, 5u);
        EXPECT_EQ(s.frames, 30u);
        EXPECT_EQ(s.frameMs.size(), 30u);
        expectFinite(s);
        EXPECT_GT(s.minMs, 0.0);
        EXPECT_LE(s.minMs, s.medianMs);
        EXPECT_LE(s.medianMs, s.p95Ms);
        EXPECT_LE(s.p95Ms, s.maxMs);
        EXPECT_LE(s.meanMs, s.maxMs);
        EXPECT_EQ(s.glErrors, 0u) << s.firstGLError;
        EXPECT_GT(harness->getLastFrameMs(), 0.0);
    }
}

TEST(Headless, SummaryOfKnownFrameTimes)
{
    std::vector<double> times;
    for (int i = 20; i >= 1; --i)
        times.push_back(double(i));
    FrameStats s = headless::summarizeFrameTimes(times);
    EXPECT_EQ(s.frames, 20u);
    EXPECT_DOUBLE_EQ(s.minMs, 1.0);
    EXPECT_DOUBLE_EQ(s.medianMs, 10.5);
    EXPECT_DOUBLE_EQ(s.p95Ms, 19.0); // ceil(0.95 * 20) = 19th smallest
    EXPECT_DOUBLE_EQ(s.maxMs, 20.0);
    EXPECT_DOUBLE_EQ(s.meanMs, 10.5);
    EXPECT_DOUBLE_EQ(s.frameMs.front(), 20.0) << "kept in render order";

    FrameStats one = headless::summarizeFrameTimes({4.0});
    EXPECT_DOUBLE_EQ(one.medianMs, 4.0);
    EXPECT_DOUBLE_EQ(one.p95Ms, 4.0);
    EXPECT_DOUBLE_EQ(one.maxMs, 4.0);

    FrameStats two = headless::summarizeFrameTimes({1.0, 3.0});
    EXPECT_DOUBLE_EQ(two.medianMs, 2.0);
    EXPECT_DOUBLE_EQ(two.p95Ms, 3.0);

    FrameStats none = headless::summarizeFrameTimes({});
    EXPECT_EQ(none.frames, 0u);
    EXPECT_TRUE(std::isnan(none.medianMs));
}

TEST(Headless, TwoHarnessesInSequenceShareAScene)
{
    // The same scene (with its program) through two contexts one after the other: the first
    // harness deletes its GL objects on close, the second compiles its own.
    osg::ref_ptr<osg::Node> scene = makeShaderScene();
    for (int round = 0; round < 2; ++round)
    {
        osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(16, 16, GL_FLOAT));
        ASSERT_TRUE(harness->valid()) << "round " << round << ": " << harness->getError();
        setFixedCamera(harness->getCamera(), kClear);
        harness->setSceneData(scene.get());
        ASSERT_TRUE(harness->renderFrame());
        osg::ref_ptr<osg::Image> image = harness->readFloat();
        ASSERT_TRUE(image.valid());
        EXPECT_NEAR(pixelFloat(*image, 8, 8).r(), kShaderValue.r(), 1e-6) << "round " << round;
        EXPECT_EQ(harness->getGLErrorCount(), 0u) << "round " << round << ": " << harness->getFirstGLError();
        harness->close();
        EXPECT_FALSE(harness->valid());
        EXPECT_FALSE(harness->renderFrame()) << "a closed harness renders nothing";
    }
    // And the box scene in a fresh 8-bit harness afterwards.
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readRGBA8();
    ASSERT_TRUE(image.valid());
    expectBoxScene(*image, false);
}

TEST(Headless, TwoHarnessesSideBySideKeepTheirOwnFrames)
{
    const osg::Vec4 otherClear(1.0f, 0.0f, 1.0f, 1.0f);
    osg::ref_ptr<HeadlessViewer> a = makeBoxHarness(64, 64);
    osg::ref_ptr<HeadlessViewer> b = makeBoxHarness(64, 64, GL_FLOAT, otherClear);
    ASSERT_TRUE(a->valid()) << a->getError();
    ASSERT_TRUE(b->valid()) << b->getError();
    ASSERT_TRUE(a->renderFrame());
    ASSERT_TRUE(b->renderFrame());
    ASSERT_TRUE(a->renderFrame());
    osg::ref_ptr<osg::Image> imageB = b->readFloat();
    osg::ref_ptr<osg::Image> imageA = a->readRGBA8();
    ASSERT_TRUE(imageA.valid());
    ASSERT_TRUE(imageB.valid());
    expectBoxScene(*imageA, false);
    expectBoxScene(*imageB, true, otherClear);
    EXPECT_EQ(a->getGLErrorCount(), 0u) << a->getFirstGLError();
    EXPECT_EQ(b->getGLErrorCount(), 0u) << b->getFirstGLError();
}

TEST(Headless, WritesAPngThatReadsBackTheSame)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(64, 64);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/headless_box.png";
    std::remove(path.c_str());
    ASSERT_TRUE(harness->writePNG(path));

    osg::ref_ptr<osg::Image> written = osgDB::readImageFile(path);
    ASSERT_TRUE(written.valid()) << "cannot read back " << path;
    osg::ref_ptr<osg::Image> frame = harness->readRGBA8();
    ASSERT_TRUE(frame.valid());
    ASSERT_EQ(written->s(), frame->s());
    ASSERT_EQ(written->t(), frame->t());
    ASSERT_EQ(written->getPixelFormat(), GLenum(GL_RGBA));
    ASSERT_EQ(written->getDataType(), GLenum(GL_UNSIGNED_BYTE));
    // Row 0 of both is the bottom row: osgDB's png plugin flips on write and on read.
    for (int y = 0; y < frame->t(); ++y)
        ASSERT_EQ(0, std::memcmp(written->data(0, y), frame->data(0, y), 4 * frame->s())) << "row " << y;
    expectBoxScene(*written, false);
}

TEST(Headless, RefusesToWriteAFloatImage)
{
    osg::ref_ptr<HeadlessViewer> harness = makeBoxHarness(16, 16, GL_FLOAT);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame());
    osg::ref_ptr<osg::Image> image = harness->readFloat();
    ASSERT_TRUE(image.valid());
    std::string error;
    EXPECT_FALSE(
        HeadlessViewer::writeImage(*image, std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/float.png", &error));
    EXPECT_NE(error.find("only 8-bit images"), std::string::npos) << error;
    EXPECT_FALSE(HeadlessViewer::writeImage(*image, "", &error));
    // A directory that does not exist.
    osg::ref_ptr<osg::Image> bytes = harness->readRGBA8();
    EXPECT_FALSE(HeadlessViewer::writeImage(*bytes, "/nonexistent-dir/x/frame.png", &error));
    EXPECT_NE(error.find("/nonexistent-dir/x/frame.png"), std::string::npos) << error;
}

TEST(Headless, BadSettingsGiveAClearErrorAndNoCrash)
{
    struct Case
    {
        HeadlessViewer::Settings settings;
        const char* expected;
    };
    std::vector<Case> cases;
    cases.push_back({settings(0, 16), "width and height must be in [1, 16384], got 0x16"});
    cases.push_back({settings(16, -3), "got 16x-3"});
    cases.push_back({settings(20000, 16), "got 20000x16"});
    cases.push_back({settings(16, 16, GL_UNSIGNED_SHORT), "colorType must be GL_UNSIGNED_BYTE or GL_FLOAT"});
    HeadlessViewer::Settings depth = settings(16, 16);
    depth.depthBits = 12;
    cases.push_back({depth, "depthBits must be 0, 16, 24 or 32, got 12"});
    HeadlessViewer::Settings stencil = settings(16, 16);
    stencil.stencilBits = 4;
    cases.push_back({stencil, "stencilBits must be 0 or 8, got 4"});

    for (const Case& c : cases)
    {
        osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(c.settings);
        EXPECT_FALSE(harness->valid());
        EXPECT_NE(harness->getError().find(c.expected), std::string::npos)
            << "error \"" << harness->getError() << "\" lacks \"" << c.expected << "\"";
        EXPECT_EQ(harness->getViewer(), nullptr);
        EXPECT_EQ(harness->getCamera(), nullptr);
        harness->setSceneData(makeBoxScene().get());
        EXPECT_FALSE(harness->renderFrame());
        EXPECT_FALSE(harness->readRGBA8().valid());
        EXPECT_FALSE(harness->readFloat().valid());
        EXPECT_FALSE(harness->writePNG(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/never.png"));
        FrameStats s = harness->timeFrames(1, 3);
        EXPECT_EQ(s.frames, 0u);
        EXPECT_TRUE(std::isnan(s.medianMs));
        harness->close();
    }
}

TEST(Headless, FallsBackTo33WhenTheVersionIsRefused)
{
    HeadlessViewer::Settings s = settings(16, 16);
    s.glMajor = 9;
    s.glMinor = 9;
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(s);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    EXPECT_TRUE(harness->usedFallbackVersion());
    EXPECT_TRUE(harness->isCompatibilityProfile());
    EXPECT_TRUE(harness->getGLMajor() > 3 || (harness->getGLMajor() == 3 && harness->getGLMinor() >= 3))
        << harness->getGLVersion();
    std::cout << "asked for 9.9, got " << harness->getGLVersion() << std::endl;
    setFixedCamera(harness->getCamera(), kClear);
    harness->setSceneData(makeBoxScene().get());
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(Headless, CountsGLErrorsFromCompilingANewScene)
{
    // A texture with an internal format GL does not know fails in glTexImage2D when the scene's
    // GL objects compile in the first frame: that error must reach the count too.
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(settings(16, 16));
    ASSERT_TRUE(harness->valid()) << harness->getError();
    setFixedCamera(harness->getCamera(), kClear);
    osg::ref_ptr<osg::Image> image = new osg::Image;
    image->allocateImage(4, 4, 1, GL_RGBA, GL_UNSIGNED_BYTE);
    std::memset(image->data(), 255, image->getTotalSizeInBytes());
    osg::ref_ptr<osg::Texture2D> texture = new osg::Texture2D(image.get());
    texture->setInternalFormat(0x1234);
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    geode->addDrawable(osg::createTexturedQuadGeometry(
        osg::Vec3(-1.0f, 0.0f, -1.0f), osg::Vec3(2.0f, 0.0f, 0.0f), osg::Vec3(0.0f, 0.0f, 2.0f)));
    geode->getOrCreateStateSet()->setTextureAttributeAndModes(0, texture.get());
    harness->setSceneData(geode.get());
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_GE(harness->getGLErrorCount(), 1u);
    EXPECT_NE(harness->getFirstGLError().find("after frame 1"), std::string::npos)
        << harness->getFirstGLError();
    const unsigned int raised = harness->getGLErrorCount();
    EXPECT_GE(headless::HeadlessViewer::getProcessGLErrorCount(), raised);
    harness->resetGLErrors(); // raised on purpose: taken back, so the run's own check passes
    EXPECT_EQ(headless::HeadlessViewer::getProcessGLErrorCount(), 0u);
}
