// CloudNode under stress: thousands of sun changes while rendering, nodes added and destroyed
// while their lighting computes, two viewers sharing a node.
#include "support/CloudNodeHarness.h"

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
                firstMismatch = "generation " + std::to_string(light->getGeneration()) + " in context " +
                                std::to_string(contextID);
        }
        generations.insert(light->getGeneration());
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
        ASSERT_EQ(drawn->getGeneration(), g) << "the light drawn is not the generation uploaded, frame " << i;
        if (i == kWarmup)
            warmMB = residentMB();
        if (i >= kWarmup && i % 100 == 0)
            peakMB = std::max(peakMB, residentMB());
    }
    const double loopSeconds =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
    const double endMB = residentMB();
    peakMB = std::max(peakMB, endMB);
    const osg::Vec3d lastSun = stressSun(kChanges);
    ASSERT_TRUE(renderUntilSun(*harness, *node, lastSun, 60.0)) << "the light never reached the last sun";

    const LightingEngine::Stats stats = node->getLightingEngine()->getStats();
    std::printf(
        "[ stress   ] %d sun changes in %d frames, %.1f s (%.2f ms a frame); %llu relights requested, "
        "%llu started, %llu published, %llu cancelled, %llu superseded; %u uploads drawn, %zu generations "
        "read back in %u frames; resident %.1f MB after %d frames, peak %.1f, end %.1f\n",
        kChanges, kChanges, loopSeconds, 1000.0 * loopSeconds / kChanges, (unsigned long long)stats.requested,
        (unsigned long long)stats.started, (unsigned long long)stats.completed,
        (unsigned long long)stats.cancelled, (unsigned long long)stats.superseded, uploadsSeen,
        readback->generations.size(), readback->readbacks, warmMB, kWarmup, peakMB, endMB);

    EXPECT_EQ(readback->mismatches, 0u)
        << "a light texture differs from its light: " << readback->firstMismatch;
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
        maxDiff =
            std::max(maxDiff, double(std::fabs(last->getRadiance()[c] - direct.light->getRadiance()[c])));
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
            slowestDestroyMs,
            std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
        for (int f = 0; f < 2; ++f)
            ASSERT_TRUE(harness->renderFrame());
    }
    const int threadsAfter = threadCount();
    std::printf(
        "[ stress   ] %d nodes added and removed: %d destroyed while lighting, %d removed while lighting "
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

    auto both = [&](const osg::Vec3d& sun)
    {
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
