// osgClouds::CloudNode in a real OSG viewer (the headless OSMesa harness, demo/headless): the node
// lights its volume on the engine's worker, uploads the light in the update traversal and draws
// the ray cast in the cull traversal; the frame read back in float is held to the CPU view pass
// (ReferenceRenderer) for the same camera, as tests/test_glsl_raycast.cpp holds the raw-GL copy.
//
// This executable links osgclouds_headless first: libOSMesa, never libGL (the link trap in
// shared/docs/DESIGN.md); OSMesaLinkOrder.test_cloudnode checks its NEEDED list.
#include <headless/HeadlessViewer.h>

#include <GL/osmesa.h>

#include "support/TestScenes.h"

#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/PathTracer>
#include <osgClouds/ReferenceRenderer>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <osg/ColorMask>
#include <osgViewer/CompositeViewer>
#include <osg/GLExtensions>
#include <osg/Geode>
#include <osg/Geometry>
#include <osg/Program>
#include <osg/Matrixd>

#include <osgDB/ReadFile>
#include <osgDB/Registry>
#include <osgUtil/IntersectionVisitor>
#include <osgUtil/LineSegmentIntersector>

#include <gtest/gtest.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <map>
#include <set>
#include <limits>
#include <string>
#include <thread>
#include <vector>

#include <unistd.h>

using headless::HeadlessViewer;
using namespace osgClouds;
using testscenes::compare;
using testscenes::Difference;

namespace
{
const int kWidth = 64;
const int kHeight = 48;

// The node's frame is held to the CPU view pass with the limits of the raw-GL parity test
// (testscenes::kMeanRadianceTol and the others, tests/support/TestScenes.h): the node feeds the
// shader the same float data; the measured values are printed by each parity case ("[ parity   ]").

osg::ref_ptr<CloudVolume> smallCloud()
{
    return testscenes::smallCloudVolume();
}

// The small cloud on non-uniform levels (thin at the bottom), for the 1-D level-centre textures.
osg::ref_ptr<CloudVolume> nonUniformCloud()
{
    osg::ref_ptr<CloudVolume> base = smallCloud();
    return testscenes::withGrid(*base, testscenes::withNonUniformLevels(base->getGrid(), 2000.0));
}

// The small cloud with its levels 1500 m above the grid origin (zLevels[0] = 1500, as heights
// above sea level put them): the box and the sampling start at the first level, not at origin.z.
osg::ref_ptr<CloudVolume> raisedCloud()
{
    osg::ref_ptr<CloudVolume> base = smallCloud();
    VolumeGrid grid = base->getGrid();
    for (double& z : grid.zLevels)
        z += 1500.0;
    return testscenes::withGrid(*base, grid);
}

const osg::Vec3d kSun(0.5, 0.3, 0.6);
const osg::Vec3d kOtherSun(-0.6, 0.2, 0.4);

ReferenceCamera outsideCamera()
{
    return testscenes::outsideCamera(kWidth, kHeight);
}

ReferenceRenderSettings viewSettings()
{
    ReferenceRenderSettings s;
    s.steps = 64;
    s.ambient = 0.1;
    return s;
}

osg::ref_ptr<CloudNode> makeNode(const CloudVolume* volume, const osg::Vec3d& sun,
                                 const LightModel& model = LightModel())
{
    osg::ref_ptr<CloudNode> node = new CloudNode;
    node->setLightModel(model);
    node->setVolume(volume);
    node->setSunDirection(sun);
    node->setRenderSettings(viewSettings());
    // Normal priority: a SCHED_IDLE worker (the default) may get no core while other tests, or a
    // sanitizer's load, keep both busy, and the bounded waits for a light would fail for that.
    node->getLightingEngine()->setWorkerPriority(LightingEngine::PRIORITY_NORMAL);
    return node;
}

// A float harness whose master camera is the ReferenceCamera: the same look-at and a symmetric
// perspective; black with alpha 0 behind, so the frame is the premultiplied cloud itself.
osg::ref_ptr<HeadlessViewer> makeHarness(const ReferenceCamera& camera, int depthBits = 24)
{
    HeadlessViewer::Settings s;
    s.width = camera.width;
    s.height = camera.height;
    s.colorType = GL_FLOAT;
    s.depthBits = depthBits;
    osg::ref_ptr<HeadlessViewer> harness = new HeadlessViewer(s);
    if (!harness->valid())
        return harness;
    osg::Camera* c = harness->getCamera();
    c->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
    c->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
    c->setProjectionMatrix(
        osg::Matrixd::perspective(camera.fovyDeg, double(camera.width) / double(camera.height), 1.0, 1e5));
    c->setViewMatrix(osg::Matrixd::lookAt(camera.eye, camera.center, camera.up));
    return harness;
}

// Renders frames until the node has uploaded a light of at least generation minGeneration (the
// frame that uploads it draws with it: update precedes cull). Bounded wait; false on timeout.
bool renderUntilLit(HeadlessViewer& harness, const CloudNode& node, std::uint64_t minGeneration,
                    double timeoutSeconds = 30.0)
{
    const auto start = std::chrono::steady_clock::now();
    for (;;)
    {
        if (!harness.renderFrame())
            return false;
        // Lit, and any fade from the previous light over (the CPU reference has one light).
        if (node.getUploadedGeneration() >= minGeneration && !node.getTechnique()->isBlendingLight())
            return true;
        const double elapsed =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (elapsed > timeoutSeconds)
            return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
}

// A float harness for camera with node as its scene, rendered until the node draws its first
// light; null (and a failure recorded) when that does not happen.
osg::ref_ptr<HeadlessViewer> litHarness(CloudNode& node, const ReferenceCamera& camera)
{
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    if (!harness->valid())
    {
        ADD_FAILURE() << harness->getError();
        return nullptr;
    }
    harness->setSceneData(&node);
    if (!renderUntilLit(*harness, node, 1))
    {
        ADD_FAILURE() << "no light within the time limit";
        return nullptr;
    }
    return harness;
}

struct Frame
{
    std::vector<float> radiance, alpha; // row 0 at the top, as RenderedImage
    bool finite = true;
    bool grey = true;
};

Frame readFrame(HeadlessViewer& harness)
{
    Frame f;
    osg::ref_ptr<osg::Image> image = harness.readFloat();
    if (!image.valid())
        return f;
    const int w = image->s();
    const int h = image->t();
    f.radiance.resize(std::size_t(w) * std::size_t(h));
    f.alpha.resize(f.radiance.size());
    for (int y = 0; y < h; ++y)
        for (int x = 0; x < w; ++x)
        {
            // The image's row 0 is the bottom one.
            const float* px = reinterpret_cast<const float*>(image->data(x, h - 1 - y));
            const std::size_t k = std::size_t(y) * std::size_t(w) + std::size_t(x);
            f.radiance[k] = px[0];
            f.alpha[k] = px[3];
            for (int c = 0; c < 4; ++c)
                f.finite = f.finite && std::isfinite(px[c]);
            f.grey = f.grey && px[0] == px[1] && px[0] == px[2];
        }
    return f;
}

// The frame against ReferenceRenderer for the light the node has uploaded.
Difference expectParity(HeadlessViewer& harness, const CloudNode& node, const ReferenceCamera& camera,
                        const std::string& what, const std::vector<double>* sceneDistance = nullptr)
{
    Difference d;
    const LightVolume* light = node.getTechnique()->getLight();
    if (!light)
    {
        ADD_FAILURE() << what << ": no light uploaded";
        return d;
    }
    osg::ref_ptr<ReferenceRenderer> renderer =
        new ReferenceRenderer(*node.getDrawnVolume(), *light, node.getEffectiveRenderSettings());
    RenderedImage cpu = renderer->render(camera, sceneDistance);
    EXPECT_TRUE(cpu.error.empty()) << cpu.error;
    const Frame f = readFrame(harness);
    if (f.radiance.size() != cpu.radiance.size())
    {
        ADD_FAILURE() << what << ": no frame of the expected size";
        return d;
    }
    EXPECT_TRUE(f.finite) << what << ": a NaN or Inf pixel";
    EXPECT_TRUE(f.grey) << what << ": a non-grey pixel";
    d = compare(cpu, f);
    testscenes::expectWithinParityTolerances(d, kWidth * kHeight, what,
                                             node.getEffectiveRenderSettings().stepCells > 0.0);
    EXPECT_EQ(harness.getGLErrorCount(), 0u) << what << ": " << harness.getFirstGLError();
    return d;
}

// True when the light drawn is that of sun (any length) and no fade is on.
bool drawsSunLight(const CloudNode& node, osg::Vec3d sun)
{
    sun.normalize();
    const LightVolume* l = node.getTechnique()->getLight();
    return l && (l->getSunDirection() - sun).length() < 1e-12 && !node.getTechnique()->isBlendingLight();
}

// Renders until the light drawn is that of sun (and no fade is on): bounded.
bool renderUntilSun(HeadlessViewer& harness, const CloudNode& node, const osg::Vec3d& sun, double timeoutSeconds)
{
    const auto start = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < timeoutSeconds)
    {
        if (!harness.renderFrame())
            return false;
        if (drawsSunLight(node, sun))
            return true;
        std::this_thread::sleep_for(std::chrono::milliseconds(2));
    }
    return false;
}

bool allZero(const Frame& f)
{
    for (std::size_t i = 0; i < f.radiance.size(); ++i)
        if (f.radiance[i] != 0.0f || f.alpha[i] != 0.0f)
            return false;
    return !f.radiance.empty();
}
} // namespace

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
        ReferenceRenderSettings s = viewSettings();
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
    harness->getCamera()->setProjectionMatrix(
        osg::Matrixd::perspective(camera.fovyDeg, double(camera.width) / double(camera.height), 500.0, 20000.0));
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
    const Difference withWall = expectParity(*harness, *node, camera, "CloudNode, a wall inside the box", &distance);
    // The wall matters: the image differs from the uncut one far beyond the parity limits.
    const RenderedImage uncut =
        renderReference(*node->getDrawnVolume(), *node->getTechnique()->getLight(), camera, node->getEffectiveRenderSettings());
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
                  mode.effects.phase == CloudEffects::PHASE_RAYLEIGH ? 1 : 2) << name;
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
    EXPECT_NEAR(node->getDrawnVolume()->opticalDepth(a, b), tall->opticalDepth(a, b), 1e-5 * tall->opticalDepth(a, b));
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
                                 "SwiftShader Device (Subzero) (0x0000C0DE)", "LLVMPIPE", "Apple Software Renderer",
                                 "GDI Generic", "Microsoft Basic Render Driver"})
        EXPECT_TRUE(CloudTechnique::isSoftwareRenderer(software)) << software;
    for (const char* hardware : {"Mesa Intel(R) UHD Graphics 620 (KBL GT2)", "NVIDIA GeForce RTX 3060/PCIe/SSE2",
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
    EXPECT_EQ(copy->getSunDirection(), kSun);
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
                  const GoldenTolerance& tolerance, const std::string& preset = "paper")
{
    SCOPED_TRACE(name);
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    CloudMode mode;
    ASSERT_TRUE(CloudMode::preset(preset, mode));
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
    std::printf("[ golden   ] %s: mean |diff| %.3f levels, max %d (limits %.2f, %d)\n", name.c_str(), mean, worst,
                tolerance.meanLevels, tolerance.maxLevels);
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

TEST(CloudNodeGolden, TerrainOccludingHalfTheCloud)
{
    // A ridge 1.5 km in front of the camera hides the cloud's lower half; the ridge is part of
    // the golden frame, so a lost occlusion (clouds drawn over it) fails as surely as a changed
    // cloud.
    ReferenceCamera c = goldenCamera();
    osg::ref_ptr<osg::Geometry> ridge = makeRidge(-2300.0, 820.0);
    expectGolden("terrain", c, ridge.get(), kGoldenTolerance);
}

TEST(CloudNode, OneRelightServesTwoViewsOfACompositeViewer)
{
    // Two osgViewer::Views of one CompositeViewer, side by side in one OSMesa context (float
    // buffer), each with its own camera on the same CloudNode: each view matches the CPU view
    // pass from its own eye, and the light is computed once.
    const ReferenceCamera left = outsideCamera();
    ReferenceCamera right = left;
    right.eye = osg::Vec3d(-3000.0, -4500.0, 400.0);
    right.center = osg::Vec3d(0.0, 0.0, 1000.0);
    const int w = left.width, h = left.height;
    const int attribs[] = {OSMESA_FORMAT, OSMESA_RGBA, OSMESA_DEPTH_BITS, 24, OSMESA_PROFILE, OSMESA_COMPAT_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION, 3, OSMESA_CONTEXT_MINOR_VERSION, 3, 0};
    OSMesaContext ctx = OSMesaCreateContextAttribs(attribs, nullptr);
    ASSERT_NE(ctx, nullptr);
    std::vector<float> buffer(std::size_t(4) * std::size_t(2 * w) * std::size_t(h), 0.0f);
    ASSERT_TRUE(OSMesaMakeCurrent(ctx, buffer.data(), GL_FLOAT, 2 * w, h));
    // Float reads unclamped (as the harness does): glClampColor is GL 3.0, reached through OSMesa.
    using ClampColor = void (*)(GLenum, GLenum);
    if (ClampColor clampColor = reinterpret_cast<ClampColor>(OSMesaGetProcAddress("glClampColor")))
        clampColor(0x891C /* GL_CLAMP_READ_COLOR */, GL_FALSE);

    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    {
        osg::ref_ptr<osgViewer::CompositeViewer> viewer = new osgViewer::CompositeViewer;
        viewer->setThreadingModel(osgViewer::ViewerBase::SingleThreaded);
        osg::ref_ptr<osgViewer::GraphicsWindowEmbedded> window = new osgViewer::GraphicsWindowEmbedded(0, 0, 2 * w, h);
        const ReferenceCamera* cams[2] = {&left, &right};
        for (int i = 0; i < 2; ++i)
        {
            osg::ref_ptr<osgViewer::View> view = new osgViewer::View;
            osg::Camera* camera = view->getCamera();
            camera->setGraphicsContext(window.get());
            camera->setViewport(new osg::Viewport(i * w, 0, w, h));
            camera->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
            camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
            camera->setProjectionMatrix(osg::Matrixd::perspective(cams[i]->fovyDeg, double(w) / double(h), 1.0, 1e5));
            camera->setViewMatrix(osg::Matrixd::lookAt(cams[i]->eye, cams[i]->center, cams[i]->up));
            camera->setDrawBuffer(GL_FRONT);
            camera->setReadBuffer(GL_FRONT);
            view->setSceneData(node.get());
            viewer->addView(view.get());
        }
        viewer->realize();
        const auto start = std::chrono::steady_clock::now();
        while (node->getUploadedGeneration() == 0 &&
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
        {
            viewer->frame();
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
        ASSERT_GT(node->getUploadedGeneration(), 0u) << "no light within the time limit";
        viewer->frame();
        glFinish();

        std::vector<float> pixels(std::size_t(4) * std::size_t(2 * w) * std::size_t(h));
        glReadPixels(0, 0, 2 * w, h, GL_RGBA, GL_FLOAT, pixels.data());
        EXPECT_EQ(glGetError(), GLenum(GL_NO_ERROR));
        const LightVolume* light = node->getTechnique()->getLight();
        for (int i = 0; i < 2; ++i)
        {
            Frame half;
            for (int y = 0; y < h; ++y)
                for (int x = 0; x < w; ++x)
                {
                    const float* p = &pixels[4 * (std::size_t(h - 1 - y) * std::size_t(2 * w) + std::size_t(i * w + x))];
                    half.radiance.push_back(p[0]);
                    half.alpha.push_back(p[3]);
                }
            RenderedImage cpu =
                renderReference(*node->getDrawnVolume(), *light, *cams[i], node->getEffectiveRenderSettings());
            expectWithinParityTolerances(compare(cpu, half), w * h,
                                         i == 0 ? "CompositeViewer, first view" : "CompositeViewer, second view");
        }
        EXPECT_EQ(node->getLightingEngine()->getStats().started, 1u);
        EXPECT_EQ(node->getLightingEngine()->getStats().completed, 1u);
        node->releaseGLObjects();
        viewer = nullptr;
    }
    OSMesaDestroyContext(ctx);
}

TEST(CloudNode, ANewLightFadesInOverTheOldOneAndNoFrameMixesUploads)
{
    // Sun A lit; sun B queued. Until B's upload is whole, every frame is A's image exactly (the
    // slabs go into the other texture); then B fades in over 4 frames, each frame between the two
    // images, and ends exactly at B's.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    node->getTechnique()->setLightBlendFrames(4);
    node->getTechnique()->setLightUploadSlabs(6);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const Frame a = readFrame(*harness);
    const std::uint64_t first = node->getUploadedGeneration();
    // Drawn for over a second before the next light (as a slow relight does): the back texture
    // was last applied long ago, but the context draws the clouds, so the upload waits for it.
    const auto drawn = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - drawn).count() < 1.3)
    {
        ASSERT_TRUE(harness->renderFrame());
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }

    node->setSunDirection(kOtherSun);
    int uploadFrames = 0, fadeFrames = 0;
    std::vector<Frame> fade;
    const auto start = std::chrono::steady_clock::now();
    while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
    {
        ASSERT_TRUE(harness->renderFrame());
        if (node->getUploadedGeneration() == first)
        {
            if (node->getTechnique()->getPendingLight())
                ++uploadFrames;
            const Frame f = readFrame(*harness);
            ASSERT_EQ(f.radiance, a.radiance) << "a frame changed before the new light was whole";
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
            continue;
        }
        if (!node->getTechnique()->isBlendingLight())
            break;
        ++fadeFrames;
        fade.push_back(readFrame(*harness));
    }
    ASSERT_GT(node->getUploadedGeneration(), first);
    EXPECT_GE(uploadFrames, 5) << "6 slabs take 6 draws (the first in the frame that queues them)";
    EXPECT_EQ(fadeFrames, 4);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    // The frame after the fade is B alone: the CPU reference of B.
    const Frame b = readFrame(*harness);
    expectParity(*harness, *node, camera, "CloudNode, after a fade");
    // Each fade frame lies between A and B, moving toward B.
    double previous = -1.0;
    for (const Frame& f : fade)
    {
        double towardB = 0.0, total = 0.0;
        for (std::size_t i = 0; i < f.radiance.size(); ++i)
        {
            const double d = double(b.radiance[i]) - double(a.radiance[i]);
            towardB += (double(f.radiance[i]) - double(a.radiance[i])) * d;
            total += d * d;
        }
        const double share = towardB / total;
        EXPECT_GT(share, previous);
        EXPECT_GT(share, 0.0);
        EXPECT_LT(share, 1.0);
        previous = share;
    }
}

TEST(CloudNode, ASunMovingEveryFrameKeepsTheDisplayUpdatedAndCatchesUp)
{
    // The small cloud relights in milliseconds, faster than an 8-slab upload and an 8-frame fade:
    // new lights must not keep replacing the one on its way (the display would never change),
    // and after the sun stops the light drawn is the last sun's.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    // Unpaced: the upload and fade logic apart from the automatic budget on llvmpipe, which lets
    // a relight go on 10 ms a frame (ANewSunRelightsAndChangesTheImage is lit through it).
    node->getLightingEngine()->setFrameBudgetMs(0.0);
    std::uint64_t last = node->getUploadedGeneration();
    int shown = 0;
    osg::Vec3d sun;
    for (int i = 1; i <= 80; ++i)
    {
        const double a = osg::DegreesToRadians(30.0 + 0.5 * i);
        sun = osg::Vec3d(std::cos(a) * 0.8, std::sin(a) * 0.8, 0.6);
        node->setSunDirection(sun);
        ASSERT_TRUE(harness->renderFrame());
        std::this_thread::sleep_for(std::chrono::milliseconds(3)); // room for the relight
        if (node->getUploadedGeneration() != last)
        {
            ++shown;
            last = node->getUploadedGeneration();
        }
    }
    EXPECT_GE(shown, 3) << "the display should follow the sun while it moves";
    EXPECT_GT(node->getLightingEngine()->getStats().completed, std::uint64_t(shown));
    EXPECT_TRUE(renderUntilSun(*harness, *node, sun, 30.0)) << "the light drawn is not the last sun's";
    expectParity(*harness, *node, camera, "CloudNode, after 80 sun changes");
}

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
    drawRealVolume(*volume, osg::Vec3d(0.2, -1.1, 1.5), 0.05f, 100, "cloudnode_wrf.png", "CloudNode, the WRF sample");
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
    drawRealVolume(*volume, osg::Vec3d(0.3, -1.6, 0.4), 0.5f, 1000, "cloudnode_vdb.png", "CloudNode, Disney's cloud");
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

namespace
{
// The cloud blown shift cells along x (clear air coming in): the next step of the weather.
osg::ref_ptr<CloudVolume> shifted(const CloudVolume& a, int shift)
{
    CloudVolume::Fields f;
    f.grid = a.getGrid();
    f.lobes = a.getLobes();
    const VolumeGrid& g = f.grid;
    const std::size_t lobes = std::size_t(f.lobes.count);
    f.extinction.assign(g.voxelCount(), 0.0f);
    f.albedo = a.getAlbedo();
    f.phaseWeights.assign(g.voxelCount() * lobes, 1.0f);
    for (int k = 0; k < g.nz; ++k)
        for (int j = 0; j < g.ny; ++j)
            for (int i = shift; i < g.nx; ++i)
            {
                const std::size_t to = g.index(i, j, k), from = g.index(i - shift, j, k);
                f.extinction[to] = a.getExtinction()[from];
                for (std::size_t l = 0; l < lobes; ++l)
                    f.phaseWeights[to * lobes + l] = a.getPhaseWeights()[from * lobes + l];
            }
    CloudVolume::Report report;
    return CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
}
} // namespace

TEST(CloudNode, EvolvingWeatherKeepsTheLightDrawnUntilTheNextAndEndsAtParity)
{
    // A sequence of two steps an hour apart, played by a CloudWeatherCallback whose time the host
    // sets (speed 0). Moving the weather replaces the volume in place: the same textures, the old
    // light drawn (no blank frame) until the new volume's light is uploaded, then CPU parity.
    osg::ref_ptr<CloudVolume> a = smallCloud();
    osg::ref_ptr<CloudVolume> b = shifted(*a, 3);
    ASSERT_TRUE(b.valid());
    osg::ref_ptr<CloudVolumeSequence> sequence = new CloudVolumeSequence;
    std::string error;
    ASSERT_TRUE(sequence->addStep(0.0, a.get(), error)) << error;
    ASSERT_TRUE(sequence->addStep(3600.0, b.get(), error)) << error;

    osg::ref_ptr<CloudNode> node = makeNode(a.get(), kSun);
    osg::ref_ptr<CloudWeatherCallback> weather = new CloudWeatherCallback(sequence.get());
    weather->setSpeed(0.0);
    weather->setUpdateInterval(60.0);
    node->addUpdateCallback(weather.get());
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    EXPECT_EQ(node->getVolume(), a.get()) << "the first step, shared";
    const std::uint64_t first = node->getUploadedGeneration();
    const Frame before = readFrame(*harness);

    weather->setWeatherTime(1800.0);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_DOUBLE_EQ(weather->getShownTime(), 1800.0);
    EXPECT_NE(node->getVolume(), a.get());
    EXPECT_TRUE(node->getTechnique()->isReplacedInPlace());
    EXPECT_TRUE(node->getTechnique()->hasLight()) << "the old light stays drawn";
    EXPECT_FALSE(allZero(readFrame(*harness))) << "a blank frame while the new volume is lit";

    ASSERT_TRUE(renderUntilLit(*harness, *node, first + 1)) << "no light of the new volume in time";
    EXPECT_EQ(node->getTechnique()->getLightAllocations(), 1u) << "the light storage is reused";
    // Half way: the optical depth is the mean of the two steps' along any ray.
    const osg::BoundingBoxd box = a->getGrid().bounds();
    const osg::Vec3d p0(box.xMin(), box.center().y(), box.center().z()), p1(box.xMax(), box.center().y(), box.center().z());
    EXPECT_NEAR(node->getVolume()->opticalDepth(p0, p1), 0.5 * (a->opticalDepth(p0, p1) + b->opticalDepth(p0, p1)),
                1e-5 * a->opticalDepth(p0, p1));
    expectParity(*harness, *node, camera, "CloudNode half way between two weather steps");
    const Frame after = readFrame(*harness);
    double change = 0.0;
    for (std::size_t i = 0; i < before.radiance.size(); ++i)
        change += std::abs(double(after.radiance[i]) - double(before.radiance[i]));
    EXPECT_GT(change / double(before.radiance.size()), 1e-4) << "the weather moved but the image did not";

    // The end of the sequence: the last step itself.
    weather->setWeatherTime(1e9);
    ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(node->getVolume(), b.get());
    EXPECT_EQ(weather->getVolumesShown(), 3u);
}

namespace
{
// Every pixel's RGBA, row 0 at the top.
std::vector<osg::Vec4f> readPixels(HeadlessViewer& harness)
{
    std::vector<osg::Vec4f> out;
    osg::ref_ptr<osg::Image> image = harness.readFloat();
    if (!image.valid())
        return out;
    for (int y = 0; y < image->t(); ++y)
        for (int x = 0; x < image->s(); ++x)
            out.push_back(*reinterpret_cast<const osg::Vec4f*>(image->data(x, image->t() - 1 - y)));
    return out;
}

// The light drawn with every value 0: the CPU reference of the sky part alone.
osg::ref_ptr<LightVolume> darkLight(const LightVolume& light)
{
    return new LightVolume(light.getGrid(), std::vector<float>(light.getRadiance().size(), 0.0f),
                           light.getSunDirection(), light.getModel());
}
} // namespace

TEST(CloudNode, ColoursArePerChannelResultsAndNightShowsTheSkyPartWithoutLightingWork)
{
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    const LightVolume* light = node->getTechnique()->getLight();
    osg::ref_ptr<ReferenceRenderer> full =
        new ReferenceRenderer(*node->getDrawnVolume(), *light, node->getEffectiveRenderSettings());
    osg::ref_ptr<LightVolume> dark = darkLight(*light);
    osg::ref_ptr<ReferenceRenderer> skyOnly =
        new ReferenceRenderer(*node->getDrawnVolume(), *dark, node->getEffectiveRenderSettings());
    const RenderedImage cpuFull = full->render(camera), cpuSky = skyOnly->render(camera);

    // A red sun and a red sky: red is the white result, green and blue are black.
    node->setColors(osg::Vec3d(1.0, 0.0, 0.0), osg::Vec3d(1.0, 0.0, 0.0));
    ASSERT_TRUE(harness->renderFrame());
    std::vector<osg::Vec4f> px = readPixels(*harness);
    ASSERT_EQ(px.size(), cpuFull.radiance.size());
    double redErr = 0.0, greenMax = 0.0;
    for (std::size_t i = 0; i < px.size(); ++i)
    {
        redErr += std::abs(px[i].r() - cpuFull.radiance[i]);
        greenMax = std::max({greenMax, double(px[i].g()), double(px[i].b())});
    }
    EXPECT_LT(redErr / px.size(), 1e-5);
    EXPECT_EQ(greenMax, 0.0);

    // A black sun: the sky part alone, as the CPU view pass gives it with a dark light.
    node->setColors(osg::Vec3d(0.0, 0.0, 0.0), osg::Vec3d(1.0, 1.0, 1.0));
    ASSERT_TRUE(harness->renderFrame());
    px = readPixels(*harness);
    double skyErr = 0.0, skyPeak = 0.0;
    for (std::size_t i = 0; i < px.size(); ++i)
    {
        skyErr += std::abs(px[i].g() - cpuSky.radiance[i]);
        skyPeak = std::max(skyPeak, double(cpuSky.radiance[i]));
    }
    ASSERT_GT(skyPeak, 0.0);
    EXPECT_LT(skyErr / px.size(), 1e-5 * std::max(1.0, skyPeak));

    // Night: the sun below -1 degree. No relight starts, the sun part is black.
    node->setColors(osg::Vec3d(1.0, 1.0, 1.0), osg::Vec3d(1.0, 1.0, 1.0));
    const std::uint64_t started = node->getLightingEngine()->getStats().started;
    node->setSunDirection(osg::Vec3d(0.5, 0.3, -0.2));
    for (int f = 0; f < 5; ++f)
        ASSERT_TRUE(harness->renderFrame());
    EXPECT_TRUE(node->isNight());
    EXPECT_EQ(node->getLightingEngine()->getStats().started, started) << "lighting work at night";
    EXPECT_EQ(node->getTechnique()->getSunColor(), osg::Vec3d(0.0, 0.0, 0.0));
    px = readPixels(*harness);
    skyErr = 0.0;
    for (std::size_t i = 0; i < px.size(); ++i)
        skyErr += std::abs(px[i].r() - cpuSky.radiance[i]);
    EXPECT_LT(skyErr / px.size(), 1e-5 * std::max(1.0, skyPeak));
    // Dawn: a relight for the risen sun, and the sun part back.
    node->setSunDirection(kOtherSun);
    ASSERT_TRUE(renderUntilLit(*harness, *node, node->getUploadedGeneration() + 1));
    EXPECT_FALSE(node->isNight());
    EXPECT_EQ(node->getTechnique()->getSunColor(), osg::Vec3d(1.0, 1.0, 1.0));
    expectParity(*harness, *node, camera, "CloudNode after the night");
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
}

TEST(CloudNode, ANodeThatStartsAtNightDrawsItsSkyPartAndIsLitAtDawn)
{
    // The night began before the node's first light: one dark light (the zeros of a sun below the
    // horizon, no sweep), so that the clouds' sky part is drawn from the first frames (they were
    // not drawn at all until dawn); nothing else is lit at night; at dawn a real relight.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), osg::Vec3d(0.5, 0.3, -0.2));
    node->setColors(osg::Vec3d(1.0, 1.0, 1.0), osg::Vec3d(1.0, 1.0, 1.0));
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    EXPECT_TRUE(node->isNight());
    EXPECT_EQ(node->getTechnique()->getSunColor(), osg::Vec3d(0.0, 0.0, 0.0));
    const LightingEngine::Stats night = node->getLightingEngine()->getStats();
    EXPECT_EQ(night.completed, 1u);
    EXPECT_EQ(night.dark, 1u);
    const std::vector<float>& radiance = node->getTechnique()->getLight()->getRadiance();
    EXPECT_TRUE(std::all_of(radiance.begin(), radiance.end(), [](float v) { return v == 0.0f; }));
    EXPECT_FALSE(allZero(readFrame(*harness))) << "the sky part is not drawn";
    expectParity(*harness, *node, camera, "CloudNode, a night start (the sky part)");
    for (int f = 0; f < 20; ++f)
        ASSERT_TRUE(harness->renderFrame());
    EXPECT_EQ(node->getLightingEngine()->getStats().started, night.started) << "more lighting work at night";

    node->setSunDirection(kSun);
    ASSERT_TRUE(renderUntilSun(*harness, *node, kSun, 30.0));
    EXPECT_FALSE(node->isNight());
    EXPECT_EQ(node->getLightingEngine()->getStats().dark, 1u);
    expectParity(*harness, *node, camera, "CloudNode, the dawn after a night start");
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
        EXPECT_NEAR(query, mc.T, 0.01 * mc.T) << "query " << query << ", path tracer " << mc.T << " +- " << mc.se;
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
    std::thread host([&] {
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

namespace
{
// A ground plane 40 km wide at groundZ, drawn with cloudsShadow(worldPos) as its colour.
osg::ref_ptr<osg::Geode> shadowGround(double groundZ)
{
    osg::ref_ptr<osg::Geometry> quad = osg::createTexturedQuadGeometry(
        osg::Vec3(-20000.0f, -20000.0f, float(groundZ)), osg::Vec3(40000.0f, 0.0f, 0.0f), osg::Vec3(0.0f, 40000.0f, 0.0f));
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
    harness->getCamera()->setViewMatrix(
        osg::Matrixd::lookAt(osg::Vec3d(15000.0, 0.0, -1500.0), osg::Vec3d(15000.0, 0.0, groundZ), osg::Vec3d(0.0, 1.0, 0.0)));
    for (int f = 0; f < 3; ++f)
        ASSERT_TRUE(harness->renderFrame());
    const osg::Vec3d away(-0.2, 0.4, 1.0);
    node->setSunDirection(away);
    ASSERT_TRUE(renderUntilSun(*harness, *node, away, 30.0)) << "the light is held back while no view draws the clouds";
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
    EXPECT_EQ(node->getLightingEngine()->getStats().shadowPasses, passes) << "a shadow pass without a receiver";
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
    harness->getCamera()->setViewMatrix(
        osg::Matrixd::lookAt(osg::Vec3d(15000.0, 0.0, -1500.0), osg::Vec3d(15000.0, 0.0, groundZ), osg::Vec3d(0.0, 1.0, 0.0)));
    harness->setSceneData(root.get());
    const auto start = std::chrono::steady_clock::now();
    while (!node->getShadowMap() && std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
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

namespace
{
// Resident memory of this process, MB (/proc/self/statm).
double residentMB()
{
    std::ifstream statm("/proc/self/statm");
    double pages = 0.0, resident = 0.0;
    statm >> pages >> resident;
    return resident * double(sysconf(_SC_PAGESIZE)) / 1048576.0;
}

// Threads of this process (/proc/self/task).
int threadCount()
{
    int n = 0;
    for (const auto& entry : std::filesystem::directory_iterator("/proc/self/task"))
    {
        (void)entry;
        ++n;
    }
    return n;
}

// After each draw of the camera: reads back the light texture the technique draws and compares
// it with the light it says it draws, value for value. A light texture holding slabs of two
// lights (a torn upload), or another light than the one named, is a mismatch.
class LightReadback : public osg::Camera::DrawCallback
{
public:
    explicit LightReadback(CloudTechnique* technique) : _technique(technique) {}

    void operator()(osg::RenderInfo& renderInfo) const override
    {
        osg::Texture3D* texture = _technique->getLightTexture();
        const LightVolume* light = _technique->getLight();
        if (!texture || !light)
            return;
        const unsigned int contextID = renderInfo.getState()->getContextID();
        osg::Texture::TextureObject* object = texture->getTextureObject(contextID);
        if (!object)
            return;
        GLint bound = 0;
        glGetIntegerv(GL_TEXTURE_BINDING_3D, &bound);
        glBindTexture(GL_TEXTURE_3D, object->id());
        std::vector<float>& buffer = _buffer[contextID];
        buffer.assign(light->getLogRadiance().size(), -1.0f);
        glPixelStorei(GL_PACK_ALIGNMENT, 4);
        glGetTexImage(GL_TEXTURE_3D, 0, GL_RED, GL_FLOAT, buffer.data());
        glBindTexture(GL_TEXTURE_3D, GLuint(bound));
        ++readbacks;
        if (buffer != light->getLogRadiance())
        {
            ++mismatches;
            if (firstMismatch.empty())
                firstMismatch = "generation " + std::to_string(light->generation) + " in context " +
                                std::to_string(contextID);
        }
        generations.insert(light->generation);
    }

    mutable unsigned int readbacks = 0;
    mutable unsigned int mismatches = 0;
    mutable std::string firstMismatch;
    mutable std::set<std::uint64_t> generations;

private:
    osg::ref_ptr<CloudTechnique> _technique;
    mutable std::map<unsigned int, std::vector<float>> _buffer;
};

// The sun of change i of a long run: a slow sweep (0.05 degrees a change: the relight threshold
// lets some through unlit), a jump of 90 degrees every 500 changes, the elevation between 15 and
// 45 degrees.
osg::Vec3d stressSun(int i)
{
    const double azimuth = osg::DegreesToRadians(0.05 * i + 90.0 * (i / 500));
    const double elevation = osg::DegreesToRadians(30.0 + 15.0 * std::sin(i * 0.002));
    return osg::Vec3d(std::cos(elevation) * std::cos(azimuth), std::cos(elevation) * std::sin(azimuth),
                      std::sin(elevation));
}

} // namespace

TEST(Stress, TenThousandSunChangesWhileRenderingTearNoLightAndEndOnTheLastSun)
{
    // One sun change a frame, 10,000 frames, the relight at normal priority so that lights keep
    // arriving while frames are drawn: every frame's light texture is read back and must be the
    // light the technique names, whole; generations only grow; memory stays flat after the
    // warm-up; the last light is the last sun's, equal to a direct computation, and the frame is
    // at CPU parity.
    const int kChanges = 10000;
    const int kWarmup = 500;
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), stressSun(0));
    node->getTechnique()->setLightUploadSlabs(4);
    node->getTechnique()->setLightBlendFrames(2);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = litHarness(*node, camera);
    ASSERT_TRUE(harness.valid());
    osg::ref_ptr<LightReadback> readback = new LightReadback(node->getTechnique());
    harness->getCamera()->addPostDrawCallback(readback.get());

    const auto start = std::chrono::steady_clock::now();
    std::uint64_t lastGeneration = node->getUploadedGeneration();
    unsigned int uploadsSeen = 0, backwards = 0;
    double warmMB = 0.0, peakMB = 0.0;
    for (int i = 1; i <= kChanges; ++i)
    {
        node->setSunDirection(stressSun(i));
        ASSERT_TRUE(harness->renderFrame()) << "frame " << i;
        const std::uint64_t g = node->getUploadedGeneration();
        if (g < lastGeneration)
            ++backwards;
        if (g != lastGeneration)
            ++uploadsSeen;
        lastGeneration = g;
        const LightVolume* drawn = node->getTechnique()->getLight();
        ASSERT_TRUE(drawn != nullptr);
        ASSERT_EQ(drawn->generation, g) << "the light drawn is not the generation uploaded, frame " << i;
        if (i == kWarmup)
            warmMB = residentMB();
        if (i >= kWarmup && i % 100 == 0)
            peakMB = std::max(peakMB, residentMB());
    }
    const double loopSeconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double endMB = residentMB();
    peakMB = std::max(peakMB, endMB);
    const osg::Vec3d lastSun = stressSun(kChanges);
    ASSERT_TRUE(renderUntilSun(*harness, *node, lastSun, 60.0)) << "the light never reached the last sun";

    const LightingEngine::Stats stats = node->getLightingEngine()->getStats();
    std::printf("[ stress   ] %d sun changes in %d frames, %.1f s (%.2f ms a frame); %llu relights requested, "
                "%llu started, %llu published, %llu cancelled, %llu superseded; %u uploads drawn, %zu generations "
                "read back in %u frames; resident %.1f MB after %d frames, peak %.1f, end %.1f\n",
                kChanges, kChanges, loopSeconds, 1000.0 * loopSeconds / kChanges,
                (unsigned long long)stats.requested, (unsigned long long)stats.started,
                (unsigned long long)stats.completed, (unsigned long long)stats.cancelled,
                (unsigned long long)stats.superseded, uploadsSeen, readback->generations.size(),
                readback->readbacks, warmMB, kWarmup, peakMB, endMB);

    EXPECT_EQ(readback->mismatches, 0u) << "a light texture differs from its light: " << readback->firstMismatch;
    EXPECT_GE(readback->readbacks, unsigned(kChanges));
    EXPECT_EQ(backwards, 0u) << "the uploaded generation went backwards";
    EXPECT_GT(uploadsSeen, 50u) << "the display should follow the sun";
    EXPECT_EQ(stats.failed, 0u);
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();
    // Flat memory: what 9,500 frames and hundreds of lights add after the warm-up. A light of the
    // small cloud is 0.1 MB; a leak of one per upload would pass 30 MB. AddressSanitizer keeps
    // freed memory in quarantine (256 MB by default), so its builds get that much more.
#if defined(__SANITIZE_ADDRESS__) || defined(__SANITIZE_THREAD__)
    const double boundMB = 300.0;
#else
    const double boundMB = 16.0;
#endif
    EXPECT_LT(peakMB - warmMB, boundMB) << "resident memory grew over the run";

    // The last light: the last sun's, the same values as lighting that sun directly.
    const LightVolume* last = node->getTechnique()->getLight();
    ASSERT_TRUE(last != nullptr);
    const LightResult direct = computeLight(*node->getDrawnVolume(), lastSun, node->getEffectiveLightModel());
    ASSERT_TRUE(direct.light.valid()) << direct.error;
    ASSERT_EQ(direct.light->getRadiance().size(), last->getRadiance().size());
    double maxDiff = 0.0;
    for (std::size_t c = 0; c < last->getRadiance().size(); ++c)
        maxDiff = std::max(maxDiff, double(std::fabs(last->getRadiance()[c] - direct.light->getRadiance()[c])));
    EXPECT_LT(maxDiff, 1e-6) << "the last light is not the last sun's";
    expectParity(*harness, *node, camera, "Stress, after 10,000 sun changes");
}

TEST(Stress, NodesAddedRemovedAndDestroyedWhileTheirLightingComputes)
{
    // A field whose relight takes a while. Each round adds a new node to a scene that keeps
    // rendering and, while its first light computes (or uploads), removes it, or removes and
    // destroys it, or lets it light, moves the sun and destroys it mid-relight. Every destruction
    // joins its worker promptly; no thread is left behind; the scene renders on without a GL
    // error, and a node added at the end still draws at parity.
    ProceduralCumulusParams p = testscenes::smallCloudParams();
    p.nx *= 3;
    p.ny *= 3;
    std::string error;
    osg::ref_ptr<CloudVolume> volume = makeProceduralCumulus(p, &error);
    ASSERT_TRUE(volume.valid()) << error;

    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> harness = makeHarness(camera);
    ASSERT_TRUE(harness->valid()) << harness->getError();
    osg::ref_ptr<osg::Group> root = new osg::Group;
    harness->setSceneData(root.get());
    ASSERT_TRUE(harness->renderFrame());
    const int threadsBefore = threadCount();

    double slowestDestroyMs = 0.0;
    int destroyedBusy = 0, removedBusy = 0, readded = 0;
    const int kRounds = 12;
    for (int round = 0; round < kRounds; ++round)
    {
        SCOPED_TRACE("round " + std::to_string(round));
        osg::ref_ptr<CloudNode> node = makeNode(volume.get(), stressSun(round * 37));
        root->addChild(node.get());
        ASSERT_TRUE(harness->renderFrame()); // the update hands the volume over: the relight starts
        const bool busy = node->getLightingEngine()->isBusy();
        const int kind = round % 3;
        if (kind == 1)
        {
            // Removed while lighting, rendered without it, added back: it lights and draws.
            root->removeChild(node.get());
            removedBusy += busy ? 1 : 0;
            for (int f = 0; f < 3; ++f)
                ASSERT_TRUE(harness->renderFrame());
            root->addChild(node.get());
            ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
            ++readded;
        }
        else if (kind == 2)
        {
            // Lit, then a new sun, and destroyed while that relight runs or uploads.
            ASSERT_TRUE(renderUntilLit(*harness, *node, 1));
            node->setSunDirection(stressSun(round * 37 + 900));
            ASSERT_TRUE(harness->renderFrame());
        }
        root->removeChild(node.get());
        const bool busyAtDestroy = node->getLightingEngine()->isBusy();
        destroyedBusy += busyAtDestroy ? 1 : 0;
        const auto t0 = std::chrono::steady_clock::now();
        node = nullptr; // the last reference: the engine cancels and joins its worker
        slowestDestroyMs = std::max(
            slowestDestroyMs, std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        for (int f = 0; f < 2; ++f)
            ASSERT_TRUE(harness->renderFrame());
    }
    const int threadsAfter = threadCount();
    std::printf("[ stress   ] %d nodes added and removed: %d destroyed while lighting, %d removed while lighting "
                "(%d added back and lit); slowest destruction %.1f ms; threads %d before, %d after\n",
                kRounds, destroyedBusy, removedBusy, readded, slowestDestroyMs, threadsBefore, threadsAfter);
    EXPECT_GE(destroyedBusy, kRounds / 3) << "the test should destroy nodes while they light";
    EXPECT_GE(removedBusy, 1);
    EXPECT_LT(slowestDestroyMs, 5000.0) << "a destruction waited for a whole relight";
    EXPECT_LE(threadsAfter, threadsBefore) << "a lighting thread outlived its node";
    EXPECT_EQ(harness->getGLErrorCount(), 0u) << harness->getFirstGLError();

    // The scene still works: a node of the small cloud draws at parity.
    osg::ref_ptr<CloudVolume> small = smallCloud();
    osg::ref_ptr<CloudNode> last = makeNode(small.get(), kSun);
    root->addChild(last.get());
    ASSERT_TRUE(renderUntilLit(*harness, *last, 1));
    expectParity(*harness, *last, camera, "Stress, after nodes came and went");
}

TEST(Stress, TwoViewersShareOneNodeAndOneThatStopsDrawingHoldsNoneBack)
{
    // One node in the scenes of two viewers (two OSMesa contexts, each with its own texture
    // objects). Both draw the first light at parity; a new sun reaches both. Then viewer B stops
    // drawing: A still gets the next light (B is not waited for beyond a second), and B's first
    // frame when it draws again is the light drawn now, whole, at parity.
    osg::ref_ptr<CloudVolume> volume = smallCloud();
    osg::ref_ptr<CloudNode> node = makeNode(volume.get(), kSun);
    const ReferenceCamera camera = outsideCamera();
    osg::ref_ptr<HeadlessViewer> a = makeHarness(camera);
    osg::ref_ptr<HeadlessViewer> b = makeHarness(camera);
    ASSERT_TRUE(a->valid() && b->valid());
    a->setSceneData(node.get());
    b->setSceneData(node.get());
    osg::ref_ptr<LightReadback> readA = new LightReadback(node->getTechnique());
    osg::ref_ptr<LightReadback> readB = new LightReadback(node->getTechnique());
    a->getCamera()->addPostDrawCallback(readA.get());
    b->getCamera()->addPostDrawCallback(readB.get());

    auto both = [&](const osg::Vec3d& sun) {
        const auto start = std::chrono::steady_clock::now();
        while (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 30.0)
        {
            if (!a->renderFrame() || !b->renderFrame())
                return false;
            // The light may have changed in B's update, after A drew: one more frame each.
            if (drawsSunLight(*node, sun))
                return a->renderFrame() && b->renderFrame();
            std::this_thread::sleep_for(std::chrono::milliseconds(2));
        }
        return false;
    };
    ASSERT_TRUE(both(kSun));
    expectParity(*a, *node, camera, "viewer A, first light");
    expectParity(*b, *node, camera, "viewer B, first light");

    node->setSunDirection(kOtherSun);
    ASSERT_TRUE(both(kOtherSun));
    expectParity(*a, *node, camera, "viewer A, second light");
    expectParity(*b, *node, camera, "viewer B, second light");

    // B stops; A alone.
    const osg::Vec3d third(0.2, -0.7, 0.5);
    node->setSunDirection(third);
    const auto t0 = std::chrono::steady_clock::now();
    ASSERT_TRUE(renderUntilSun(*a, *node, third, 30.0)) << "viewer A is held back by viewer B, which stopped";
    const double waitedS = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    expectParity(*a, *node, camera, "viewer A, third light, B stopped");
    // B again: its first frame already draws the third light whole.
    ASSERT_TRUE(b->renderFrame());
    expectParity(*b, *node, camera, "viewer B, first frame back");
    std::printf("[ stress   ] two viewers, one node: A got the light B stopped for in %.2f s; read back "
                "%u (A) and %u (B) light textures, %u and %u mismatches\n",
                waitedS, readA->readbacks, readB->readbacks, readA->mismatches, readB->mismatches);
    EXPECT_EQ(readA->mismatches, 0u) << readA->firstMismatch;
    EXPECT_EQ(readB->mismatches, 0u) << readB->firstMismatch;
    EXPECT_GT(readB->readbacks, 0u);
    EXPECT_EQ(a->getGLErrorCount(), 0u) << a->getFirstGLError();
    EXPECT_EQ(b->getGLErrorCount(), 0u) << b->getFirstGLError();
}
