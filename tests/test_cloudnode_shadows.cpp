// CloudNode's cloud shadows, views that stop drawing, and a broken shader.
#include "support/CloudNodeHarness.h"

namespace
{
// A ground plane 40 km wide at groundZ, drawn with cloudsShadow(worldPos) as its colour.
osg::ref_ptr<osg::Geode> shadowGround(double groundZ)
{
    osg::ref_ptr<osg::Geometry> quad =
        osg::createTexturedQuadGeometry(osg::Vec3(-20000.0f, -20000.0f, float(groundZ)),
                                        osg::Vec3(40000.0f, 0.0f, 0.0f), osg::Vec3(0.0f, 40000.0f, 0.0f));
    osg::ref_ptr<osg::Geode> ground = new osg::Geode;
    ground->addDrawable(quad.get());
    osg::ref_ptr<osg::Program> program = new osg::Program;
    program->addShader(new osg::Shader(osg::Shader::VERTEX, R"(
varying vec3 v_world;
void main() { v_world = gl_Vertex.xyz; gl_Position = gl_ModelViewProjectionMatrix * gl_Vertex; })"));
    program->addShader(new osg::Shader(osg::Shader::FRAGMENT, R"(
varying vec3 v_world;
float cloudsShadow(vec3 worldPos);
void main() { gl_FragColor = vec4(vec3(cloudsShadow(v_world)), 1.0); })"));
    program->addShader(CloudNode::getShadowShader());
    ground->getOrCreateStateSet()->setAttributeAndModes(program.get());
    return ground;
}
} // namespace

TEST(CloudNode, ShadowsDarkenTheTerrainUnderACloudAndCostNothingWithoutAReceiver)
{
    // A ground plane 2 km below the grid, drawn with cloudsShadow(worldPos) as its colour, seen
    // from under the clouds looking down.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    const osg::Vec3d sun(0.3, 0.2, 1.0);
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), sun);
    const double groundZ = -2000.0;
    osg::ref_ptr<osg::Geode> ground = shadowGround(groundZ);
    node->addShadowReceiver(ground.get());
    osg::ref_ptr<osg::Group> root = new osg::Group;
    root->addChild(ground.get());
    root->addChild(node.get());

    ReferenceCamera camera;
    camera.width = kWidth;
    camera.height = kHeight;
    camera.fovyDeg = 90.0;
    camera.eye = osg::Vec3d(0.0, 0.0, -100.0);
    camera.center = osg::Vec3d(0.0, 0.0, groundZ);
    camera.up = osg::Vec3d(0.0, 1.0, 0.0);
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(root.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
    EXPECT_EQ(node->getNumActiveShadowReceivers(), 1u);
    ASSERT_NE(node->getShadowMap(), nullptr) << "a receiver in the scene: the shadow pass ran";
    EXPECT_GE(node->getLightingEngine()->getStats().shadowPasses, 1u);
    ASSERT_TRUE(harness->renderFrame());

    // Each pixel against the table's value at the ground point it sees.
    const std::vector<osg::Vec4f> px = readPixels(*harness);
    ASSERT_EQ(px.size(), std::size_t(kWidth * kHeight));
    double minShadow = 1.0, maxShadow = 0.0, maxErr = 0.0;
    for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x)
        {
            const osg::Vec3d d = camera.rayDirection(x, y);
            const osg::Vec3d p = camera.eye + d * ((groundZ - camera.eye.z()) / d.z());
            const double expected = node->getShadowMap()->lookup(p);
            const double got = px[std::size_t(y) * kWidth + x].r();
            maxErr = std::max(maxErr, std::abs(got - expected));
            minShadow = std::min(minShadow, got);
            maxShadow = std::max(maxShadow, got);
        }
    EXPECT_LT(maxErr, 0.02) << "the receiver's shadow against the table";
    EXPECT_LT(minShadow, 0.6) << "under a cloud the ground is darker";
    EXPECT_GT(maxShadow, 0.98) << "beside the clouds it is not";
    // The table itself against the optical depth toward the sun from the ground.
    osg::Vec3d s = sun;
    s.normalize();
    for (const osg::Vec3d& p : {osg::Vec3d(-600.0, -400.0, groundZ), osg::Vec3d(300.0, 500.0, groundZ)})
    {
        const double direct = std::exp(-volume->opticalDepth(p, p + s * 1e5));
        EXPECT_NEAR(node->getShadowMap()->lookup(p), direct, 0.05) << p.x() << " " << p.y();
    }
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();

    // The view turned to the ground 15 km away, the clouds out of it: the shadows still follow
    // the sun (the light and its table are no longer held back for a view that draws no cloud).
    const osg::Matrixd under = harness->getCamera()->getViewMatrix();
    harness->getCamera()->setViewMatrix(osg::Matrixd::lookAt(
        osg::Vec3d(15000.0, 0.0, -1500.0), osg::Vec3d(15000.0, 0.0, groundZ), osg::Vec3d(0.0, 1.0, 0.0)));
    for (int f = 0; f < 3; ++f)
        ASSERT_TRUE(harness->renderFrame());
    const osg::Vec3d away(-0.2, 0.4, 1.0);
    node->setSunDirection(away);
    ASSERT_TRUE(renderUntilSun(*harness, *node, away, 30.0))
        << "the light is held back while no view draws the clouds";
    osg::Vec3d tableSun = node->getShadowMap()->sunDirection;
    tableSun.normalize();
    EXPECT_LT((tableSun - osg::Vec3d(away) / away.length()).length(), 1e-9) << "the shadows froze";
    harness->getCamera()->setViewMatrix(under);

    // The receiver removed from the scene: the next relights compute no table.
    root->removeChild(ground.get());
    const std::uint64_t passes = node->getLightingEngine()->getStats().shadowPasses;
    node->setSunDirection(kOtherSun);
    ASSERT_TRUE(renderUntilLit(*harness, *node, node->getUploadedGeneration() + 1));
    EXPECT_EQ(node->getNumActiveShadowReceivers(), 0u);
    EXPECT_EQ(node->getLightingEngine()->getShadowMapTexels(), 0);
    EXPECT_EQ(node->getLightingEngine()->getStats().shadowPasses, passes)
        << "a shadow pass without a receiver";
}

TEST(CloudNode, ShadowsFallBeforeTheCloudsAreFirstSeen)
{
    // A view of the ground 15 km from the clouds from the first frame on: the clouds are never
    // drawn, and their shadows are there all the same, from the first light's table, and follow
    // the sun.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const double groundZ = -2000.0;
    osg::ref_ptr<osg::Geode> ground = shadowGround(groundZ);
    node->addShadowReceiver(ground.get());
    osg::ref_ptr<osg::Group> root = new osg::Group;
    root->addChild(ground.get());
    root->addChild(node.get());
    ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->getCamera()->setViewMatrix(osg::Matrixd::lookAt(
        osg::Vec3d(15000.0, 0.0, -1500.0), osg::Vec3d(15000.0, 0.0, groundZ), osg::Vec3d(0.0, 1.0, 0.0)));
    harness->setSceneData(root.get());
    const auto start = std::chrono::steady_clock::now();
    while (!node->getShadowMap() &&
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
        ASSERT_TRUE(harness->renderFrame());
    ASSERT_NE(node->getShadowMap(), nullptr) << "no shadows until the clouds are seen";
    EXPECT_FALSE(node->getTechnique()->hasLight()) << "the clouds were drawn";
    osg::Vec3d tableSun = node->getShadowMap()->sunDirection, sun = kSun;
    tableSun.normalize();
    sun.normalize();
    EXPECT_LT((tableSun - sun).length(), 1e-9);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudNode, LightsTakenWhileNoViewDrawsTheCloudsAreDrawnWholeWhenOneDoesAgain)
{
    // The view turned away (the clouds culled) between lights: the lights are not held back for
    // it (nothing waits for a view that draws no cloud), and the first frame that draws the
    // clouds again has the newest light whole, at parity. (The first light waits for a first
    // view of the clouds.)
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const osg::Matrixd toward = harness->getCamera()->getViewMatrix();
    // 20 km back, looking further away: the node's bounding sphere is behind the view.
    osg::Vec3d back = camera.eye - camera.center;
    back.normalize();
    const osg::Matrixd awayView =
        osg::Matrixd::lookAt(camera.eye + back * 20000.0, camera.eye + back * 40000.0, camera.up);
    for (const osg::Vec3d& sun : {kOtherSun, osg::Vec3d(-0.2, 0.4, 1.0)})
    {
        harness->getCamera()->setViewMatrix(awayView);
        ASSERT_TRUE(harness->renderFrame());
        EXPECT_TRUE(allZero(readFrame(*harness))) << "the clouds are in the view turned away";
        node->setSunDirection(sun);
        ASSERT_TRUE(renderUntilSun(*harness, *node, sun, 30.0)) << "the light is held back for no view";
        harness->getCamera()->setViewMatrix(toward);
        ASSERT_TRUE(harness->renderFrame());
        expectParity(*harness, *node, camera, "CloudNode, a light drawn after no view drew it");
    }
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudNode, ABrokenShaderIsLoggedTheCloudsGoOffAndTheSceneRendersOn)
{
    // An override of clouds_raycast.frag on the data path that does not compile.
    osgDB::FilePathList& paths = osgDB::Registry::instance()->getDataFilePathList();
    paths.push_front(std::string(OSGCLOUDS_TEST_SOURCE_DIR) + "/shader_fixtures_gl_broken");
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    paths.pop_front();
    // An opaque red quad over the left half of the view, in front of the cloud.
    const ReferenceCamera camera = outsideCamera();
    osg::Vec3d forward = camera.center - camera.eye;
    forward.normalize();
    const osg::Vec3d right = forward ^ camera.up, up = right ^ forward;
    const osg::Vec3d centre = camera.eye + forward * 500.0 - right * 250.0;
    osg::ref_ptr<osg::Geometry> quad = osg::createTexturedQuadGeometry(
        osg::Vec3(centre - right * 250.0 - up * 1000.0), osg::Vec3(right * 500.0), osg::Vec3(up * 2000.0));
    osg::ref_ptr<osg::Vec4Array> red = new osg::Vec4Array;
    red->push_back(osg::Vec4(1.0f, 0.0f, 0.0f, 1.0f));
    quad->setColorArray(red.get(), osg::Array::BIND_OVERALL);
    osg::ref_ptr<osg::Geode> wall = new osg::Geode;
    wall->addDrawable(quad.get());
    wall->getOrCreateStateSet()->setMode(GL_LIGHTING, osg::StateAttribute::OFF);
    wall->getOrCreateStateSet()->setMode(GL_CULL_FACE, osg::StateAttribute::OFF);
    osg::ref_ptr<osg::Group> root = new osg::Group;
    root->addChild(wall.get());
    root->addChild(node.get());
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(root.get());
    // The program is first used at the first draw, after the first light: bounded in time.
    const auto start = std::chrono::steady_clock::now();
    while (!node->getTechnique()->hasProgramFailed() &&
           std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
    {
        ASSERT_TRUE(harness->renderFrame());
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    ASSERT_TRUE(node->getTechnique()->hasProgramFailed()) << "the broken program was not noticed";
    const std::string& error = node->getTechnique()->getError();
    EXPECT_NE(error.find("failed to compile or link"), std::string::npos) << error;
    EXPECT_NE(error.find("this_is_not_declared"), std::string::npos) << "the compiler's log: " << error;
    // Frames go on: the red wall drawn, no cloud anywhere else, no GL error.
    for (int f = 0; f < 3; ++f)
        ASSERT_TRUE(harness->renderFrame());
    const std::vector<osg::Vec4f> px = readPixels(*harness);
    std::size_t redPixels = 0, other = 0;
    for (const osg::Vec4f& p : px)
    {
        if (p.r() > 0.99f && p.g() == 0.0f)
            ++redPixels;
        else if (p.r() != 0.0f || p.a() != 0.0f)
            ++other;
    }
    EXPECT_GT(redPixels, px.size() / 5) << "the rest of the scene must still render";
    EXPECT_EQ(other, 0u) << "nothing but the wall: the clouds are off";
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

// ---------------------------------------------------------------------------------------------
// Stress: a sun that never stops, nodes coming and going while they light, two viewers on one node.
