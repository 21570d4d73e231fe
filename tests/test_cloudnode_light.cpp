// CloudNode's light over time: one relight for several views, a new light faded in, a sun that
// moves every frame, evolving weather, colours and night.
#include "support/CloudNodeHarness.h"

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
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           24,
                           OSMESA_PROFILE,
                           OSMESA_COMPAT_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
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
        osg::ref_ptr<osgViewer::GraphicsWindowEmbedded> window =
            new osgViewer::GraphicsWindowEmbedded(0, 0, 2 * w, h);
        const ReferenceCamera* cams[2] = {&left, &right};
        for (int i = 0; i < 2; ++i)
        {
            osg::ref_ptr<osgViewer::View> view = new osgViewer::View;
            osg::Camera* camera = view->getCamera();
            camera->setGraphicsContext(window.get());
            camera->setViewport(new osg::Viewport(i * w, 0, w, h));
            camera->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
            camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
            camera->setProjectionMatrix(
                osg::Matrixd::perspective(cams[i]->fovyDeg, double(w) / double(h), 1.0, 1e5));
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
                    const float* p =
                        &pixels[4 * (std::size_t(h - 1 - y) * std::size_t(2 * w) + std::size_t(i * w + x))];
                    half.radiance.push_back(p[0]);
                    half.alpha.push_back(p[3]);
                }
            RenderedImage cpu = renderReference(*node->getDrawnVolume(), *light, *cams[i],
                                                node->getEffectiveRenderSettings());
            expectWithinParityTolerances(compare(cpu, half), w * h,
                                         i == 0 ? "CompositeViewer, first view"
                                                : "CompositeViewer, second view");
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
    const osg::Vec3d p0(box.xMin(), box.center().y(), box.center().z()),
        p1(box.xMax(), box.center().y(), box.center().z());
    EXPECT_NEAR(node->getVolume()->opticalDepth(p0, p1),
                0.5 * (a->opticalDepth(p0, p1) + b->opticalDepth(p0, p1)), 1e-5 * a->opticalDepth(p0, p1));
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
