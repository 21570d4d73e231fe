// osgClouds::CloudNode in a real OSG viewer (the headless OSMesa harness, demo/headless): the node
// lights its volume on the engine's worker, uploads the light in the update traversal and draws
// the ray cast in the cull traversal; the frame read back in float is held to the CPU view pass
// (ReferenceRenderer) for the same camera, as tests/test_glsl_raycast.cpp holds the raw-GL copy.
//
// This executable links osgclouds_headless first: libOSMesa, never libGL (the link trap in
// shared/docs/DESIGN.md); OSMesaLinkOrder.test_cloudnode checks its NEEDED list.
//
// Split by subject: this file (parity with the CPU view pass, effects, limits, views, copies),
// test_cloudnode_golden.cpp, _light.cpp (relights, fades, weather, night), _data.cpp (the real
// files, the visibility query), _shadows.cpp, _stress.cpp; helpers in support/CloudNodeHarness.h.
#include "support/CloudNodeHarness.h"

TEST(CloudNode, MatchesTheReferenceRenderer)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(node.get());

    // The first frame: nothing is drawn until a light has been uploaded.
    ASSERT_TRUE(harness->renderFrame());
    if (node->getUploadedGeneration() == 0)
    {
        EXPECT_TRUE(allZero(readFrame(*harness))) << "drawn before the first light";
    }

    ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << "no light within the time limit";
    EXPECT_GE(node->getLightingEngine()->getGeneration(), 1u);
    expectParity(*harness, *node, camera, "CloudNode, outside, uniform z, ambient 0.1, 64 steps");
}

TEST(CloudNode, MatchesTheReferenceOnNonUniformLevels)
{
    osg::ref_ptr<CloudVolume> volume = nonUniformCloud();
    ASSERT_FALSE(volume->getGrid().isUniformZ());
    LightModel model;
    model.downsample = 2;
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun, model);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    EXPECT_EQ(node->getTechnique()->getLight()->getGrid().nx, 12);
    const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
    EXPECT_NE(defines.find("CLOUDS_NONUNIFORM_Z"), defines.end());
    expectParity(*harness, *node, camera, "CloudNode, non-uniform z, light downsample 2, 64 steps");
}

TEST(CloudNode, MatchesTheReferenceWithARaisedFirstLevel)
{
    osg::ref_ptr<CloudVolume> volume = raisedCloud();
    ASSERT_TRUE(volume->getGrid().isUniformZ());
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    ReferenceCamera camera = outsideCamera();
    camera.eye.z() += 1500.0;
    camera.center.z() += 1500.0;
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    expectParity(*harness, *node, camera, "CloudNode, first level 1500 m above the origin");
}

TEST(CloudNode, MatchesTheReferenceWithStepCellsSkippingAndEarlyExit)
{
    // The default view pass's knobs together: steps of 0.3 cells capped at 256, macro cells of
    // 2^3 cells skipped, early exit at T < 0.01; on uniform and on non-uniform levels (the macro
    // levels are then non-uniform too).
    for (int grid = 0; grid < 2; ++grid)
    {
        osg::ref_ptr<CloudVolume> volume = grid ? nonUniformCloud() : smallCloud();
        osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
        RenderSettings s = viewSettings();
        s.steps = 256;
        s.stepCells = 0.3;
        s.skipEmpty = true;
        s.skipBlock = 2;
        s.earlyExitTransmittance = 0.01;
        node->setRenderSettings(s);
        const ReferenceCamera camera = outsideCamera();
        osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
        ASSERT_TRUE(harness.valid());
        const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
        EXPECT_NE(defines.find("CLOUDS_SKIP_EMPTY"), defines.end());
        EXPECT_NE(defines.find("CLOUDS_EARLY_EXIT"), defines.end());
        EXPECT_GT(node->getTechnique()->getEmptySpaceGrid().emptyShare(), 0.05);
        expectParity(*harness, *node, camera,
                     grid ? "CloudNode, non-uniform z, 0.3-cell steps, skipping, early exit"
                          : "CloudNode, uniform z, 0.3-cell steps, skipping, early exit");
        // Switched off again: the define goes and the same image stays.
        s.skipEmpty = false;
        node->setRenderSettings(s);
        ASSERT_TRUE(harness->renderFrame());
        EXPECT_EQ(defines.find("CLOUDS_SKIP_EMPTY"), defines.end());
        expectParity(*harness, *node, camera, "CloudNode, the same without skipping");
    }
}

TEST(CloudNode, OpaqueGeometryInsideTheBoxCutsTheRays)
{
    // A wall at y = 1200 m, from the ground to 1100 m, crossing the cloud (the box is
    // [-1500, 1500] x [-1500, 1500] x [0, 2000]): it writes depth only, so the frame is the cloud alone,
    // with every ray ending at the wall where the wall is in front of the box's far side. The CPU
    // reference gets the same ends as distances along the pixel rays. The projection's near plane
    // is 500 m, so depth quantisation moves an end by under 1 cm at these distances.
    const double wallY = 1200.0, wallTop = 1100.0;
    osg::ref_ptr<osg::Geometry> wall = new osg::Geometry;
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    v->push_back(osg::Vec3(-6000.0f, float(wallY), 0.0f));
    v->push_back(osg::Vec3(6000.0f, float(wallY), 0.0f));
    v->push_back(osg::Vec3(6000.0f, float(wallY), float(wallTop)));
    v->push_back(osg::Vec3(-6000.0f, float(wallY), float(wallTop)));
    wall->setVertexArray(v.get());
    wall->addPrimitiveSet(new osg::DrawArrays(GL_QUADS, 0, 4));
    wall->getOrCreateStateSet()->setAttributeAndModes(new osg::ColorMask(false, false, false, false));
    wall->getOrCreateStateSet()->setMode(GL_CULL_FACE, osg::StateAttribute::OFF);

    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    osg::ref_ptr<osg::Group> root = new osg::Group;
    root->addChild(wall.get());
    root->addChild(node.get());
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->getCamera()->setProjectionMatrix(osg::Matrixd::perspective(
        camera.fovyDeg, double(camera.width) / double(camera.height), 500.0, 20000.0));
    harness->setSceneData(root.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << "no light within the time limit";

    std::vector<double> distance(std::size_t(kWidth) * kHeight, std::numeric_limits<double>::infinity());
    int cut = 0;
    for (int y = 0; y < kHeight; ++y)
        for (int x = 0; x < kWidth; ++x)
        {
            const osg::Vec3d d = camera.rayDirection(x, y);
            if (d.y() <= 0.0)
                continue;
            const double t = (wallY - camera.eye.y()) / d.y();
            const osg::Vec3d hit = camera.eye + d * t;
            if (hit.z() >= 0.0 && hit.z() <= wallTop && std::abs(hit.x()) <= 6000.0)
            {
                distance[std::size_t(y) * kWidth + std::size_t(x)] = t;
                ++cut;
            }
        }
    ASSERT_GT(cut, kWidth * kHeight / 8) << "the wall should cover part of the image";
    const Difference withWall =
        expectParity(*harness, *node, camera, "CloudNode, a wall inside the box", &distance);
    // The wall matters: the image differs from the uncut one far beyond the parity limits.
    const RenderedImage uncut = renderReference(*node->getDrawnVolume(), *node->getTechnique()->getLight(),
                                                camera, node->getEffectiveRenderSettings());
    const Difference againstUncut = compare(uncut, readFrame(*harness));
    EXPECT_GT(againstUncut.meanRadiance, 100.0 * testscenes::kMeanRadianceTol) << describe(againstUncut);
    (void)withWall;

    // Without the scene's depth the far faces behind the wall fail the depth test: those pixels
    // lose the whole cloud (the old way, right only with nothing opaque inside the box).
    node->getTechnique()->setSceneDepth(false);
    ASSERT_TRUE(harness->renderFrame());
    const Frame f = readFrame(*harness);
    int lost = 0;
    for (std::size_t i = 0; i < distance.size(); ++i)
        lost += std::isfinite(distance[i]) && f.alpha[i] == 0.0f && uncut.alpha[i] > 0.01f ? 1 : 0;
    EXPECT_GT(lost, 0);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudNode, InCloudOffDrawsNothingFromInside)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    ReferenceCamera camera = outsideCamera();
    camera.eye = osg::Vec3d(0.0, -1000.0, 900.0); // inside the box
    camera.center = osg::Vec3d(0.0, 3000.0, 900.0);
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    expectParity(*harness, *node, camera, "CloudNode, eye inside the box");
    node->getTechnique()->setInCloud(false);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_TRUE(allZero(readFrame(*harness)));
}

TEST(CloudNode, EveryPresetMatchesTheReference)
{
    // Each preset's lighting, phase and view pass through the node, against the CPU view pass of
    // the drawn (phase-converted) volume with the effective settings.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    const ReferenceCamera camera = outsideCamera();
    for (const std::string& name : CloudMode::presetNames())
    {
        CloudMode mode;
        ASSERT_TRUE(CloudMode::preset(name, mode));
        osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
        node->setMode(mode);
        osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
        ASSERT_TRUE(harness->valid()) << harness->getError();
        harness->setSceneData(node.get());
        ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << name << ": no light within the time limit";
        EXPECT_EQ(node->getTechnique()->getLight()->getModel().mode, mode.lightModel.mode) << name;
        EXPECT_EQ(node->getDrawnVolume()->getLobes().count,
                  mode.effects.phase == CloudEffects::PHASE_RAYLEIGH ? 1 : 2)
            << name;
        const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
        EXPECT_EQ(defines.count("CLOUDS_JITTER"), mode.renderSettings.jitter ? 1u : 0u) << name;
        EXPECT_EQ(defines.count("CLOUDS_SKIP_EMPTY"), mode.renderSettings.skipEmpty ? 1u : 0u) << name;
        // The drawn lobes' kinds as a constant, unused lobes isotropic.
        const PhaseLobes& lobes = node->getDrawnVolume()->getLobes();
        std::string kinds = "ivec4(";
        for (int l = 0; l < 4; ++l)
            kinds += std::to_string(l < lobes.count ? lobes.kind[l] : 0) + (l < 3 ? "," : ")");
        ASSERT_EQ(defines.count("CLOUDS_LOBE_KINDS"), 1u) << name;
        EXPECT_EQ(defines.at("CLOUDS_LOBE_KINDS").first, kinds) << name;
        expectParity(*harness, *node, camera, "CloudNode, preset " + name);
    }
}

TEST(CloudNode, EffectsSwitchedOffLeaveTheWorkAndTheShader)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    CloudMode mode;
    ASSERT_TRUE(CloudMode::preset("paper", mode));
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    node->setMode(mode);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
    EXPECT_EQ(defines.count("CLOUDS_JITTER"), 1u);
    EXPECT_EQ(defines.count("CLOUDS_SCENE_DEPTH"), 1u);

    CloudEffects off = node->getEffects();
    off.multipleScattering = false;
    off.jitter = false;
    off.sceneDepth = false;
    off.ambientSky = false;
    node->setEffects(off);
    EXPECT_EQ(node->getEffectiveLightModel().mode, LightModel::SINGLE);
    EXPECT_EQ(node->getEffectiveRenderSettings().ambient, 0.0);
    EXPECT_EQ(defines.count("CLOUDS_JITTER"), 0u);
    EXPECT_EQ(defines.count("CLOUDS_SCENE_DEPTH"), 0u);
    // The relight for the new model is a single-scattering one, and the image follows it.
    const std::uint64_t before = node->getUploadedGeneration();
    ASSERT_TRUE(renderUntilLit(*harness, *node, before + 1)) << "no relight after the effects changed";
    EXPECT_EQ(node->getTechnique()->getLight()->getModel().mode, LightModel::SINGLE);
    expectParity(*harness, *node, camera, "CloudNode, paper with every effect off");
}

// The haze is the scene's: set with setHaze() alone, kept through modes and render settings,
// compiled in only while a density is set, drawn as the CPU view pass draws it (item 9), copied.
TEST(CloudNode, HazeIsTheScenesDrawnAsTheReferenceAndNotCompiledInWithout)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const osg::StateSet::DefineList& defines = node->getTechnique()->getStateSet()->getDefineList();
    EXPECT_EQ(node->getHazeDensity(), 0.0);
    EXPECT_EQ(defines.count("CLOUDS_HAZE"), 0u);

    const osg::Vec3d grey(0.4, 0.4, 0.4);
    node->setHaze(2e-4, grey);
    EXPECT_EQ(node->getEffectiveRenderSettings().hazeDensity, 2e-4);
    EXPECT_EQ(node->getHazeColor(), grey);
    EXPECT_EQ(defines.count("CLOUDS_HAZE"), 1u);
    ASSERT_TRUE(harness->renderFrame());
    expectParity(*harness, *node, camera, "CloudNode, haze 2e-4 /m in grey 0.4");

    // Neither a mode nor render settings carry an atmosphere; bad values change nothing.
    CloudMode mode;
    ASSERT_TRUE(CloudMode::preset("paper", mode));
    node->setMode(mode);
    RenderSettings settings = node->getRenderSettings();
    settings.hazeDensity = 0.0;
    node->setRenderSettings(settings);
    EXPECT_EQ(node->getHazeDensity(), 2e-4);
    {
        const osg::NotifySeverity level = osg::getNotifyLevel();
        osg::setNotifyLevel(osg::FATAL);
        node->setHaze(std::nan(""), grey);
        node->setHaze(-1e-4, grey);
        node->setHaze(1e-4, osg::Vec3d(-1.0, 0.0, 0.0));
        node->setHaze(1e-4, osg::Vec3d(0.0, std::nan(""), 0.0));
        node->setHaze(1e-4, grey, -5.0);
        osg::setNotifyLevel(level);
    }
    EXPECT_EQ(node->getHazeDensity(), 2e-4);
    EXPECT_EQ(node->getHazeColor(), grey);
    EXPECT_EQ(node->getHazeScaleHeight(), 1200.0);
    settings.hazeScaleHeight = 10.0;
    node->setRenderSettings(settings);
    EXPECT_EQ(node->getHazeScaleHeight(), 1200.0);

    osg::ref_ptr<CloudNode> copy = dynamic_cast<CloudNode*>(node->clone(osg::CopyOp::SHALLOW_COPY));
    ASSERT_TRUE(copy.valid());
    EXPECT_EQ(copy->getHazeDensity(), 2e-4);
    EXPECT_EQ(copy->getHazeColor(), grey);

    node->setHaze(0.0, grey);
    EXPECT_EQ(defines.count("CLOUDS_HAZE"), 0u);
}

TEST(CloudNode, IntersectionQueriesDoNotHitTheProxyBox)
{
    // A line of sight straight through the cloud volume finds no geometry: the box is drawing
    // machinery, and height-above-terrain or picking queries must see through it.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    osg::ref_ptr<osgUtil::LineSegmentIntersector> line =
        new osgUtil::LineSegmentIntersector(osg::Vec3d(0.0, 0.0, 5000.0), osg::Vec3d(0.0, 0.0, -5000.0));
    osgUtil::IntersectionVisitor iv(line.get());
    node->accept(iv);
    EXPECT_FALSE(line->containsIntersections());
    EXPECT_TRUE(node->getBound().valid()); // yet the node keeps the volume's bound for culling
}

TEST(CloudNode, AVolumeBeyondTheTextureLimitIsCoarsenedWithANoticeAndDrawn)
{
    // 4 x 4 x 3000 levels: valid as a volume, but longer than 2048 texels on one side.
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(4, 4, 3000, osg::Vec3d(-1200, -1200, 0), osg::Vec3d(600.0, 600.0, 1.0));
    f.extinction.assign(f.grid.voxelCount(), 0.0f);
    for (int k = 500; k < 2500; ++k)
        for (int c = 0; c < 16; ++c)
            f.extinction[std::size_t(k) * 16 + std::size_t(c)] = 0.002f * float(1 + (k % 7));
    f.albedo.assign(1, 0.9f);
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> tall = CloudVolume::create(f, CloudVolume::REJECT, report);
    ASSERT_TRUE(tall.valid()) << report.error;
    osg::ref_ptr<CloudNode> node = makeNode(tall.get(), kSun);
    ReferenceCamera camera = outsideCamera();
    camera.center = osg::Vec3d(0.0, 0.0, 1500.0);
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    // Drawn and lit at 4 x 4 x 1500 (every 2 levels averaged), the optical depth kept.
    EXPECT_TRUE(node->getTechnique()->getError().empty()) << node->getTechnique()->getError();
    EXPECT_EQ(node->getCoarsening(), osg::Vec3i(1, 1, 2));
    ASSERT_NE(node->getDrawnVolume(), nullptr);
    EXPECT_EQ(node->getDrawnVolume()->getGrid().nz, 1500);
    const osg::Vec3d a(10.0, 10.0, -1.0), b(10.0, 10.0, 3001.0);
    EXPECT_NEAR(node->getDrawnVolume()->opticalDepth(a, b), tall->opticalDepth(a, b),
                1e-5 * tall->opticalDepth(a, b));
    EXPECT_FALSE(allZero(readFrame(*harness)));
    expectParity(*harness, *node, camera, "CloudNode, a coarsened volume");
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    // The technique by itself still refuses what it cannot hold, and says why.
    osg::ref_ptr<CloudTechnique> technique = new CloudTechnique;
    technique->setVolume(tall.get());
    EXPECT_NE(technique->getError().find("3000"), std::string::npos) << technique->getError();
    EXPECT_NE(technique->getError().find("2048"), std::string::npos) << technique->getError();
    technique->setMaxTextureSize(4096);
    technique->setVolume(tall.get());
    EXPECT_TRUE(technique->getError().empty());
}

TEST(CloudNode, AContextsOwn3DTextureLimitIsQueriedAndRespected)
{
    // The technique reads each context's GL_MAX_3D_TEXTURE_SIZE in cull (OSG asked the context
    // when it was made current). A context that holds only 16 texels a side (set in its
    // extensions here: llvmpipe itself holds 2048): the small cloud is not applied there until
    // the node has coarsened it, then drawn at parity, with no GL error at any frame.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    const VolumeGrid& g = volume->getGrid();
    ASSERT_GT(std::max({g.nx, g.ny, g.nz}), 16);
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    ASSERT_TRUE(harness->renderFrame()); // an empty frame: the context has been made current
    const unsigned int contextID = harness->getCamera()->getGraphicsContext()->getState()->getContextID();
    osg::GLExtensions* ext = osg::GLExtensions::Get(contextID, false);
    ASSERT_NE(ext, nullptr) << "OSG had not queried the context";
    EXPECT_EQ(ext->maxTexture3DSize, harness->getMax3DTextureSize());
    ext->maxTexture3DSize = 16;
    harness->setSceneData(node.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
    EXPECT_EQ(node->getTechnique()->getContextTextureLimit(), 16);
    EXPECT_EQ(node->getTechnique()->getMaxTextureSize(), 16);
    const VolumeGrid& drawn = node->getDrawnVolume()->getGrid();
    EXPECT_LE(std::max({drawn.nx, drawn.ny, drawn.nz}), 16);
    EXPECT_GT(node->getCoarsening().x() * node->getCoarsening().y() * node->getCoarsening().z(), 1);
    EXPECT_TRUE(node->getError().empty()) << node->getError();
    EXPECT_FALSE(allZero(readFrame(*harness)));
    expectParity(*harness, *node, camera, "CloudNode, fitted to the context's texture limit");
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    ext->maxTexture3DSize = harness->getMax3DTextureSize();
}

TEST(CloudNode, AVolumeBeyondTheMemoryBudgetIsRefusedBeforeAnythingIsMadeForIt)
{
    // The budget one byte short of what the node needs for the small cloud: refused with the
    // sizes named, no copy, no texture, no relight started, nothing drawn, no GL error. The
    // budget raised to what it needs: drawn at parity. The default budget follows
    // OSGCLOUDS_VOLUME_BUDGET_MB.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const std::uint64_t needed = node->memoryNeeded(*volume);
    EXPECT_GT(needed, volume->getGrid().voxelCount() * 16u);
    node->setMemoryBudget(needed - 1);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(node.get());
    for (int f = 0; f < 5; ++f)
        ASSERT_TRUE(harness->renderFrame());
    EXPECT_NE(node->getError().find("memory budget"), std::string::npos) << node->getError();
    EXPECT_NE(node->getError().find("setMemoryBudget"), std::string::npos) << node->getError();
    EXPECT_EQ(node->getDrawnVolume(), nullptr);
    EXPECT_EQ(node->getTechnique()->getVolume(), nullptr);
    EXPECT_EQ(node->getLightingEngine()->getStats().started, 0u);
    EXPECT_TRUE(allZero(readFrame(*harness)));
    EXPECT_DOUBLE_EQ(node->transmittance(camera.eye, camera.center), 1.0);

    node->setMemoryBudget(needed);
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
    EXPECT_TRUE(node->getError().empty()) << node->getError();
    expectParity(*harness, *node, camera, "CloudNode, within its memory budget");

    // A budget set again on the lit node: the same volume is set again (its own phase, not
    // coarsened). Nothing changes: the light drawn stays, no frame goes blank, no relight (it
    // once drew nothing from then on).
    const std::uint64_t lit = node->getUploadedGeneration();
    const std::uint64_t started = node->getLightingEngine()->getStats().started;
    node->setMemoryBudget(2 * needed);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(node->getDrawnVolume(), volume.get());
    EXPECT_TRUE(node->getTechnique()->isReplacedInPlace());
    EXPECT_TRUE(node->getTechnique()->hasLight());
    EXPECT_FALSE(allZero(readFrame(*harness))) << "a blank frame";
    ASSERT_TRUE(renderUntilLit(*harness, *node, lit, 10.0)) << "the light is not drawn";
    EXPECT_EQ(node->getUploadedGeneration(), lit);
    EXPECT_EQ(node->getLightingEngine()->getStats().started, started);
    expectParity(*harness, *node, camera, "CloudNode, its budget set again");

    // The default: the environment's budget (0.1 MB here, below the small cloud's needs).
    ASSERT_GT(needed, std::uint64_t(0.1 * 1048576.0));
    setenv("OSGCLOUDS_VOLUME_BUDGET_MB", "0.1", 1);
    node->setMemoryBudget(0);
    ASSERT_TRUE(harness->renderFrame());
    unsetenv("OSGCLOUDS_VOLUME_BUDGET_MB");
    EXPECT_NE(node->getError().find("memory budget of 0.1 MB"), std::string::npos) << node->getError();
    EXPECT_EQ(node->getDrawnVolume(), nullptr);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudNode, TwoViewsShareOneRelight)
{
    // A master camera and a slave camera side by side in one viewer, the slave's eye 600 m to
    // the right: each view casts its rays from its own eye (per-view state), and one relight of
    // the view-independent light serves both.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera left = outsideCamera();
    ReferenceCamera right = left;
    osg::Vec3d side = (left.center - left.eye) ^ left.up;
    side.normalize();
    right.eye += side * 600.0;
    right.center += side * 600.0;
    ReferenceCamera wide = left;
    wide.width = 2 * left.width;
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(wide);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    osg::Camera* master = harness->getCamera();
    master->setViewport(0, 0, left.width, left.height);
    master->setProjectionMatrix(
        osg::Matrixd::perspective(left.fovyDeg, double(left.width) / double(left.height), 1.0, 1e5));
    osg::ref_ptr<osg::Camera> slave = new osg::Camera;
    slave->setGraphicsContext(master->getGraphicsContext());
    slave->setViewport(new osg::Viewport(left.width, 0, left.width, left.height));
    slave->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
    slave->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
    slave->setDrawBuffer(master->getDrawBuffer());
    slave->setReadBuffer(master->getReadBuffer());
    // The slave's view is the master's times this offset: the world moved 600 m left in eye space.
    harness->getViewer()->addSlave(slave.get(), osg::Matrixd::identity(),
                                   osg::Matrixd::translate(-600.0, 0.0, 0.0));
    harness->setSceneData(node.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1)) << "no light within the time limit";
    ASSERT_TRUE(harness->renderFrame());

    const Frame f = readFrame(*harness);
    ASSERT_EQ(f.radiance.size(), std::size_t(wide.width) * std::size_t(wide.height));
    EXPECT_TRUE(f.finite);
    struct Half
    {
        std::vector<float> radiance, alpha;
    };
    auto half = [&](int x0)
    {
        Half h;
        for (int y = 0; y < left.height; ++y)
            for (int x = 0; x < left.width; ++x)
            {
                const std::size_t k = std::size_t(y) * std::size_t(wide.width) + std::size_t(x0 + x);
                h.radiance.push_back(f.radiance[k]);
                h.alpha.push_back(f.alpha[k]);
            }
        return h;
    };
    const LightVolume* light = node->getTechnique()->getLight();
    ASSERT_NE(light, nullptr);
    const Half a = half(0), b = half(left.width);
    RenderedImage cpuLeft = renderReference(*volume, *light, left, node->getRenderSettings());
    RenderedImage cpuRight = renderReference(*volume, *light, right, node->getRenderSettings());
    expectWithinParityTolerances(compare(cpuLeft, a), left.width * left.height,
                                 "CloudNode, master view of two");
    expectWithinParityTolerances(compare(cpuRight, b), left.width * left.height,
                                 "CloudNode, slave view of two");
    EXPECT_NE(a.radiance, b.radiance); // two eyes, two images
    EXPECT_EQ(node->getLightingEngine()->getStats().started, 1u);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudTechnique, SoftwareRenderersAreKnownByTheirGLRenderer)
{
    for (const char* software : {"llvmpipe (LLVM 15.0.6, 256 bits)", "softpipe", "Software Rasterizer",
                                 "SwiftShader Device (Subzero) (0x0000C0DE)", "LLVMPIPE",
                                 "Apple Software Renderer", "GDI Generic", "Microsoft Basic Render Driver"})
        EXPECT_TRUE(CloudTechnique::isSoftwareRenderer(software)) << software;
    for (const char* hardware :
         {"Mesa Intel(R) UHD Graphics 620 (KBL GT2)", "NVIDIA GeForce RTX 3060/PCIe/SSE2",
          "AMD Radeon RX 6800 (navi21, LLVM 15.0.6, DRM 3.49, 6.1.0-13-amd64)", "Apple M2", ""})
        EXPECT_FALSE(CloudTechnique::isSoftwareRenderer(hardware)) << hardware;
}

TEST(CloudNode, ANewSunRelightsAndChangesTheImage)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(node.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
    const std::uint64_t first = node->getUploadedGeneration();
    const Frame before = readFrame(*harness);
    // OSMesa draws on a software GL (llvmpipe here): the node has told its lighting, whose
    // automatic budget then paces the relight below (it finishes frame by frame).
    const LightingEngine& engine = *node->getLightingEngine();
    const bool software = CloudTechnique::isSoftwareRenderer(harness->getGLRenderer());
    EXPECT_EQ(node->getTechnique()->drawsOnSoftwareRenderer(), software) << harness->getGLRenderer();
    EXPECT_EQ(engine.getSoftwareRenderer(), software);
    EXPECT_TRUE(engine.isFrameBudgetAutomatic());
    EXPECT_EQ(engine.getFrameBudgetMs(), software ? LightingEngine::kSoftwareFrameBudgetMs : 0.0);

    node->setSunDirection(kOtherSun);
    ASSERT_TRUE(renderUntilLit(*harness, *node, first + 1)) << "no relight within the time limit";
    EXPECT_GT(node->getLightingEngine()->getGeneration(), first);
    osg::Vec3d sun = node->getTechnique()->getLight()->getSunDirection();
    osg::Vec3d expected = kOtherSun;
    sun.normalize();
    expected.normalize();
    EXPECT_NEAR((sun - expected).length(), 0.0, 1e-9);
    const Frame after = readFrame(*harness);
    ASSERT_EQ(before.radiance.size(), after.radiance.size());
    double change = 0.0;
    for (std::size_t i = 0; i < before.radiance.size(); ++i)
        change += std::abs(double(after.radiance[i]) - double(before.radiance[i]));
    EXPECT_GT(change / double(before.radiance.size()), 1e-4) << "the image did not change with the sun";
    // The same light grid again: the image and the texture storage are reused.
    EXPECT_EQ(node->getTechnique()->getLightAllocations(), 1u);
    expectParity(*harness, *node, camera, "CloudNode after a relight");
}

TEST(CloudNode, MetaNodeAndCopy)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    EXPECT_STREQ(node->className(), "CloudNode");
    EXPECT_STREQ(node->libraryName(), "osgClouds");

    osg::ref_ptr<osg::Object> cloned = node->clone(osg::CopyOp::DEEP_COPY_ALL);
    osg::ref_ptr<CloudNode> copy = dynamic_cast<CloudNode*>(cloned.get());
    ASSERT_TRUE(copy.valid());
    EXPECT_TRUE(copy->isSameKindAs(node.get()));
    EXPECT_EQ(copy->getVolume(), volume.get()) << "the immutable volume is shared";
    EXPECT_EQ(copy->getSunDirection(), node->getSunDirection());
    EXPECT_NEAR(copy->getSunDirection().length(), 1.0, 1e-15) << "kept as a unit vector";
    EXPECT_LT((copy->getSunDirection() - kSun / kSun.length()).length(), 1e-15);
    EXPECT_EQ(copy->getRenderSettings().steps, 64);
    EXPECT_NE(copy->getLightingEngine(), node->getLightingEngine()) << "each copy lights on its own";
    EXPECT_NE(copy->getTechnique(), node->getTechnique());
    osg::ref_ptr<osg::Object> fresh = node->cloneType();
    EXPECT_NE(dynamic_cast<CloudNode*>(fresh.get()), nullptr);

    // The copy draws the same frame as the original.
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(copy.get());
    ASSERT_TRUE(renderUntilLit(*harness, *copy, 1));
    expectParity(*harness, *copy, camera, "a copy of a CloudNode");
}

TEST(CloudNode, ReleaseGLObjectsThenDrawsAgain)
{
    // Never drawn: release and resize do nothing harmful.
    osg::ref_ptr<CloudNode> idle = new CloudNode;
    idle->releaseGLObjects(nullptr);
    idle->resizeGLObjectBuffers(4);

    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    harness->setSceneData(node.get());
    ASSERT_TRUE(renderUntilLit(*harness, *node, 1));

    // Released with the context current (the harness makes it current per frame), then the
    // context closed: the same node in a fresh context compiles and uploads everything again and
    // draws the same image.
    node->releaseGLObjects(harness->getCamera()->getGraphicsContext()->getState());
    node->resizeGLObjectBuffers(8);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    harness->close();
    node->releaseGLObjects(nullptr);

    osg::ref_ptr<HeadlessViewer> again = makeHarness(camera);
    ASSERT_TRUE(again->valid()) << again->getError();
    again->setSceneData(node.get());
    ASSERT_TRUE(again->renderFrame());
    expectParity(*again, *node, camera, "CloudNode released and drawn in a new context");
}
