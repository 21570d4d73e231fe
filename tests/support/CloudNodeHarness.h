// The harness of the CloudNode tests (tests/test_cloudnode*.cpp, one executable): a real OSG
// viewer (the headless OSMesa harness, demo/headless) drawing the node, read back in float and
// held to the CPU view pass (ReferenceRenderer) for the same camera.
#ifndef OSGCLOUDS_TESTS_CLOUDNODEHARNESS_H
#define OSGCLOUDS_TESTS_CLOUDNODEHARNESS_H

#include <headless/HeadlessViewer.h>

#include <GL/osmesa.h>

#include "TestScenes.h"

#include <osgClouds/CloudNode>
#include <osgClouds/CloudTechnique>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/reference/ReferenceRenderer>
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

namespace cloudnodetest
{
const int kWidth = 64;
const int kHeight = 48;

// The node's frame is held to the CPU view pass with the limits of the raw-GL parity test
// (testscenes::kMeanRadianceTol and the others, tests/support/TestScenes.h): the node feeds the
// shader the same float data; the measured values are printed by each parity case ("[ parity   ]").

inline osg::ref_ptr<CloudVolume> smallCloud()
{
    return testscenes::smallCloudVolume();
}

// The small cloud on non-uniform levels (thin at the bottom), for the 1-D level-centre textures.
inline osg::ref_ptr<CloudVolume> nonUniformCloud()
{
    osg::ref_ptr<CloudVolume> base = smallCloud();
    return testscenes::withGrid(*base, testscenes::withNonUniformLevels(base->getGrid(), 2000.0));
}

// The small cloud with its levels 1500 m above the grid origin (zLevels[0] = 1500, as heights
// above sea level put them): the box and the sampling start at the first level, not at origin.z.
inline osg::ref_ptr<CloudVolume> raisedCloud()
{
    osg::ref_ptr<CloudVolume> base = smallCloud();
    VolumeGrid grid = base->getGrid();
    for (double& z : grid.zLevels)
        z += 1500.0;
    return testscenes::withGrid(*base, grid);
}

const osg::Vec3d kSun(0.5, 0.3, 0.6);
const osg::Vec3d kOtherSun(-0.6, 0.2, 0.4);

inline ReferenceCamera outsideCamera()
{
    return testscenes::outsideCamera(kWidth, kHeight);
}

inline RenderSettings viewSettings()
{
    RenderSettings s;
    s.steps = 64;
    s.ambient = 0.1;
    return s;
}

inline osg::ref_ptr<CloudNode> makeNode(const CloudVolume* volume, const osg::Vec3d& sun,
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
inline osg::ref_ptr<HeadlessViewer> makeHarness(const ReferenceCamera& camera, int depthBits = 24)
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
inline bool renderUntilLit(HeadlessViewer& harness, const CloudNode& node, std::uint64_t minGeneration,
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
inline osg::ref_ptr<HeadlessViewer> litHarness(CloudNode& node, const ReferenceCamera& camera)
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

inline Frame readFrame(HeadlessViewer& harness)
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
inline Difference expectParity(HeadlessViewer& harness, const CloudNode& node, const ReferenceCamera& camera,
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
    // 9. The haze in the frame's red (the tests' haze colours are grey).
    for (std::size_t i = 0; i < cpu.haze.size(); ++i)
        cpu.radiance[i] += float(node.getHazeColor().x()) * cpu.haze[i];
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
inline bool drawsSunLight(const CloudNode& node, osg::Vec3d sun)
{
    sun.normalize();
    const LightVolume* l = node.getTechnique()->getLight();
    return l && (l->getSunDirection() - sun).length() < 1e-12 && !node.getTechnique()->isBlendingLight();
}

// Renders until the light drawn is that of sun (and no fade is on): bounded.
inline bool renderUntilSun(HeadlessViewer& harness, const CloudNode& node, const osg::Vec3d& sun,
                           double timeoutSeconds)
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

inline bool allZero(const Frame& f)
{
    for (std::size_t i = 0; i < f.radiance.size(); ++i)
        if (f.radiance[i] != 0.0f || f.alpha[i] != 0.0f)
            return false;
    return !f.radiance.empty();
}
// Every pixel's RGBA, row 0 at the top.
inline std::vector<osg::Vec4f> readPixels(HeadlessViewer& harness)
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

} // namespace cloudnodetest

using namespace cloudnodetest;

#endif
