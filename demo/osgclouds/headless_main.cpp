// osgclouds-headless: the demo rendered with OSMesa. PNG frames and summary.json in --out, an
// animated GIF with --gif, or the per-effect cost table with --cost-table. The windowed osgclouds
// runs this when asked for --headless or when there is no display.
#include "DemoScene.h"

#include <headless/HeadlessViewer.h>

#include <osg/ArgumentParser>
#include <osg/Notify>
#include <osgDB/FileUtils>
#include <osgDB/ReadFile>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <iostream>
#include <sstream>
#include <thread>

#include <osgClouds/LightingEngine>

#include <osgClouds/LightVolume>

#include <osgClouds/CloudTechnique>

namespace
{
using namespace demo;

// The median as the frame statistics take it (the mean of the middle two for an even count; NaN
// for none).
double median(const std::vector<double>& v)
{
    return headless::summarizeFrameTimes(v).medianMs;
}

// A JSON string (null when empty) and a JSON number (null when not finite), as the bench writes
// them.
std::string jsonString(const std::string& text)
{
    return text.empty() ? "null" : cli::Json::quote(text);
}

std::string number(double v)
{
    return cli::Json::number(v);
}

// The harness for the scene, its camera at the demo's fixed projection.
osg::ref_ptr<headless::HeadlessViewer> makeViewer(DemoScene& scene, const Options& o)
{
    headless::HeadlessViewer::Settings s;
    s.width = o.width;
    s.height = o.height;
    osg::ref_ptr<headless::HeadlessViewer> viewer = new headless::HeadlessViewer(s);
    if (!viewer->valid())
        throw std::runtime_error("headless context: " + viewer->getError());
    osg::Camera* camera = viewer->getCamera();
    camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
    camera->setProjectionMatrix(scene.projection(double(o.width) / double(o.height)));
    camera->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 1.0f));
    viewer->setSceneData(scene.getRoot());
    return viewer;
}

struct LightingProbe
{
    double dawnHours = 0.0, noonHours = 0.0, dawnElevation = 0.0, noonElevation = 0.0;
    double difference = std::nan("");
    /** The noon sun on the layer's tops, seen from above (tops.png): the mean display luminance
     *  (Rec. 709 weights of the 8-bit sRGB values, 0..1) of the pixels the clouds change (by more
     *  than 8 of 255 against the same frame without them), and how many they are. */
    double topsLuminance = std::nan("");
    long long topsPixels = 0;
};

// Mean Rec. 709 luminance of the display values of withClouds where it differs from without.
double cloudLuminance(const osg::Image& withClouds, const osg::Image& without, long long& pixels)
{
    pixels = 0;
    if (withClouds.s() != without.s() || withClouds.t() != without.t())
        return std::nan("");
    double sum = 0.0;
    for (int y = 0; y < withClouds.t(); ++y)
        for (int x = 0; x < withClouds.s(); ++x)
        {
            const unsigned char* a = withClouds.data(x, y);
            const unsigned char* b = without.data(x, y);
            int diff = 0;
            for (int ch = 0; ch < 3; ++ch)
                diff = std::max(diff, std::abs(int(a[ch]) - int(b[ch])));
            if (diff <= 8)
                continue;
            sum += (0.2126 * a[0] + 0.7152 * a[1] + 0.0722 * a[2]) / 255.0;
            ++pixels;
        }
    return pixels ? sum / double(pixels) : std::nan("");
}

double meanDifference(const osg::Image& a, const osg::Image& b)
{
    if (a.s() != b.s() || a.t() != b.t())
        return std::nan("");
    const unsigned int channels = std::min(3u, osg::Image::computeNumComponents(a.getPixelFormat()));
    double sum = 0.0;
    std::size_t n = 0;
    for (int y = 0; y < a.t(); ++y)
        for (int x = 0; x < a.s(); ++x)
            for (unsigned int ch = 0; ch < channels; ++ch, ++n)
                sum += std::abs(double(a.data(x, y)[ch]) - double(b.data(x, y)[ch])) / 255.0;
    return n ? sum / double(n) : std::nan("");
}

LightingProbe probeLighting(DemoScene& scene, headless::HeadlessViewer& viewer, const Options& o)
{
    LightingProbe p;
    // Dawn: the morning hour the sun is 8 degrees up (bisection between midnight and noon).
    osgClouds::SolarTime st = o.start;
    double lo = 0.0, hi = 12.0;
    for (int i = 0; i < 50; ++i)
    {
        st.localHours = 0.5 * (lo + hi);
        (osgClouds::solarPosition(st).elevationDeg < 8.0 ? lo : hi) = st.localHours;
    }
    p.dawnHours = 0.5 * (lo + hi);
    // Noon: the highest sun (golden section between 9 and 15).
    double a = 9.0, b = 15.0;
    for (int i = 0; i < 60; ++i)
    {
        const double c = b - 0.618 * (b - a), d = a + 0.618 * (b - a);
        st.localHours = c;
        const double ec = osgClouds::solarPosition(st).elevationDeg;
        st.localHours = d;
        const double ed = osgClouds::solarPosition(st).elevationDeg;
        (ec > ed ? b : a) = ec > ed ? d : c;
    }
    p.noonHours = 0.5 * (a + b);
    osg::ref_ptr<osg::Image> images[2];
    scene.setHudVisible(false);
    for (int k = 0; k < 2; ++k)
    {
        scene.setLocalHoursOverride(k == 0 ? p.dawnHours : p.noonHours);
        osgClouds::CloudNode* clouds = scene.getClouds();
        const auto start = std::chrono::steady_clock::now();
        bool lit = false;
        // The probe's sun first (the flight may have ended at night), then frames until its light.
        scene.update(0.0, viewer.getCamera(), true, 0.0, false);
        while (!lit && clouds->getTechnique()->getError().empty() && !clouds->isNight() &&
               std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() < 120.0)
        {
            scene.update(0.0, viewer.getCamera(), true, 0.0, false);
            viewer.renderFrame(0.0);
            const osgClouds::LightVolume* light = clouds->getTechnique()->getLight();
            lit = light && light->getSunDirection() * scene.getCurrentSun().direction > 0.99999 &&
                  !clouds->getTechnique()->isBlendingLight();
            if (!lit)
                std::this_thread::sleep_for(std::chrono::milliseconds(5));
        }
        (k == 0 ? p.dawnElevation : p.noonElevation) = scene.getCurrentSun().elevationDeg;
        images[k] = viewer.readRGBA8();
        if (images[k].valid())
            headless::HeadlessViewer::writeImage(*images[k], o.outDir + (k == 0 ? "/dawn.png" : "/noon.png"));
    }
    // The tops: the noon sun (still set), an eye 4 km above the layer's top and 8 km from the
    // volume's centre on the sun's side, looking at the centre at the top's height (the sun
    // behind the camera); the frame with the clouds and without them.
    if (scene.getClouds()->getVolume() && !scene.getClouds()->isNight())
    {
        const osg::BoundingBoxd box = scene.getClouds()->getVolume()->getGrid().bounds();
        osg::Vec3d toSun = scene.getCurrentSun().direction;
        toSun.z() = 0.0;
        if (toSun.length2() < 1e-12)
            toSun = osg::Vec3d(1.0, 0.0, 0.0);
        toSun.normalize();
        const osg::Vec3d center(box.center().x(), box.center().y(), scene.getLayerTop());
        const osg::Vec3d eye = center + toSun * 8000.0 + osg::Vec3d(0.0, 0.0, 4000.0);
        viewer.getCamera()->setViewMatrixAsLookAt(eye, center, osg::Vec3d(0.0, 0.0, 1.0));
        osg::ref_ptr<osg::Image> tops[2];
        for (int k = 0; k < 2; ++k)
        {
            scene.getClouds()->setNodeMask(k == 0 ? ~0u : 0u);
            // A few frames: the view's light reaches the new view's textures (already drawn).
            for (int f = 0; f < 3; ++f)
            {
                scene.update(0.0, viewer.getCamera(), false, 0.0, false);
                viewer.renderFrame(0.0);
            }
            tops[k] = viewer.readRGBA8();
        }
        scene.getClouds()->setNodeMask(~0u);
        if (tops[0].valid() && tops[1].valid())
        {
            headless::HeadlessViewer::writeImage(*tops[0], o.outDir + "/tops.png");
            p.topsLuminance = cloudLuminance(*tops[0], *tops[1], p.topsPixels);
        }
    }
    scene.setLocalHoursOverride(std::nan(""));
    scene.setHudVisible(true);
    if (images[0].valid() && images[1].valid())
        p.difference = meanDifference(*images[0], *images[1]);
    return p;
}

// Frames until the first light is drawn (bounded), with progress on stderr.
double waitForFirstLight(DemoScene& scene, headless::HeadlessViewer& viewer, const Options& o)
{
    const auto start = std::chrono::steady_clock::now();
    double last = -1.0;
    for (;;)
    {
        scene.update(0.0, viewer.getCamera(), true, 0.0);
        viewer.renderFrame(0.0);
        const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
        if (scene.getClouds()->getUploadedGeneration() > 0 &&
            !scene.getClouds()->getTechnique()->isBlendingLight())
            return s * 1000.0;
        if (!scene.getClouds()->getTechnique()->getError().empty())
            return s * 1000.0; // nothing to draw (the clouds are off); a night has its dark light
        if (!o.quiet && s - last >= 1.0)
        {
            std::fprintf(stderr, "osgclouds: computing the first light... %.0f s\n", s);
            last = s;
        }
        if (s > 600.0)
            throw std::runtime_error("no light within 10 minutes");
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
}

int runFlight(const Options& o)
{
    if (!o.quiet)
        std::fprintf(stderr, "osgclouds: building the scene%s\n",
                     o.volumeFile.empty() ? " (the built-in cloud field)"
                                          : (" from " + o.volumeFile).c_str());
    const auto buildStart = std::chrono::steady_clock::now();
    DemoScene scene(o);
    const double buildMs =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - buildStart).count();
    osg::ref_ptr<headless::HeadlessViewer> viewer = makeViewer(scene, o);
    if (!osgDB::makeDirectory(o.outDir))
        throw std::runtime_error("cannot create " + o.outDir);
    const double firstLightMs = waitForFirstLight(scene, *viewer, o);
    scene.resetFrameCounters();
    if (!o.quiet)
        std::fprintf(stderr, "osgclouds: scene %.0f ms, first light %.0f ms; flying %d frames\n", buildMs,
                     firstLightMs, o.frames);

    // Simulated time: the flight's seconds spread over the frames.
    const double dt = o.flightSeconds / double(o.frames);
    std::vector<double> frameMs;
    std::vector<std::string> pngs;
    std::vector<std::pair<double, double>> sunTrack; // local hours, elevation of written frames
    unsigned int lightWaits = 0;
    double waitMs = 0.0, maxAge = 0.0;
    for (int f = 0; f < o.frames; ++f)
    {
        const double t = f * dt;
        scene.update(t, viewer->getCamera(), true, frameMs.empty() ? 0.0 : frameMs.back());
        // A recording, not a trainer: when the light drawn is too far from the sun, untimed frames
        // until it catches up (the sun held where it is). Night needs no light.
        const bool cloudsOff = !scene.getClouds()->getTechnique()->getError().empty();
        if (o.maxLightAgeDeg > 0.0 && !cloudsOff && !scene.getClouds()->isNight() &&
            scene.getLightAgeDeg() > o.maxLightAgeDeg)
        {
            const auto waitStart = std::chrono::steady_clock::now();
            ++lightWaits;
            // No frame to share the cores with while it waits: the relight unpaced (on a software
            // GL the automatic budget gives it 10 ms a frame), then the node's own budget again.
            osgClouds::LightingEngine* engine = scene.getClouds()->getLightingEngine();
            const bool automatic = engine->isFrameBudgetAutomatic();
            const double budget = engine->getFrameBudgetMs();
            engine->setFrameBudgetMs(0.0);
            while (scene.getLightAgeDeg() > o.maxLightAgeDeg &&
                   scene.getClouds()->getTechnique()->getError().empty() &&
                   std::chrono::duration<double>(std::chrono::steady_clock::now() - waitStart).count() < 60.0)
            {
                // The relight alone on the cores first, then frames to upload and fade it in.
                scene.getClouds()->getLightingEngine()->waitIdle(60000.0);
                viewer->renderFrame(t);
                scene.update(t, viewer->getCamera(), true, frameMs.empty() ? 0.0 : frameMs.back(), false);
                std::this_thread::sleep_for(std::chrono::milliseconds(2));
            }
            engine->setFrameBudgetMs(automatic ? -1.0 : budget);
            waitMs += std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - waitStart)
                          .count();
        }
        maxAge = std::max(maxAge, scene.getClouds()->isNight() ? 0.0 : scene.getLightAgeDeg());
        viewer->renderFrame(t);
        frameMs.push_back(viewer->getLastFrameMs());
        const double elevation = scene.getCurrentSun().elevationDeg;
        const bool write = o.pngEvery > 0 && (f % o.pngEvery == 0 || f == o.frames - 1);
        if (write)
        {
            char name[64];
            std::snprintf(name, sizeof(name), "frame_%05d.png", f);
            const std::string path = o.outDir + "/" + name;
            if (!viewer->writePNG(path))
                throw std::runtime_error("cannot write " + path);
            pngs.push_back(name);
            sunTrack.push_back({scene.getCurrentLocalHours(), elevation});
        }
        if (!o.quiet && (f + 1) % 60 == 0)
            std::fprintf(stderr, "osgclouds: frame %d of %d, %.1f ms, sun %.1f deg\n", f + 1, o.frames,
                         frameMs.back(), elevation);
    }
    const headless::FrameStats fs = headless::summarizeFrameTimes(frameMs);
    // The flight's counts, before the lighting probe renders more frames.
    const RunCounters c = scene.getCounters();
    const osgClouds::LightingEngine::Stats ls = scene.getClouds()->getLightingEngine()->getStats();
    const unsigned int receivers = scene.getClouds()->getNumActiveShadowReceivers();

    // The lighting probe: the first frame's view under the dawn sun (8 degrees up in the morning)
    // and under the noon sun, each once its light is drawn; dawn.png, noon.png and how much they
    // differ (mean |difference| of their 8-bit RGB, 0..1): the same view, only the sun changed.
    LightingProbe probe = probeLighting(scene, *viewer, o);
    std::string gif;
    if (o.gif && !pngs.empty())
    {
        // ImageMagick assembles the written frames (Debian: imagemagick).
        const std::string out = o.outDir + "/flight.gif";
        const int delay = std::max(2, int(std::lround(100.0 * dt * std::max(1, o.pngEvery))));
        const std::string command = "convert -delay " + std::to_string(delay) + " -loop 0 '" + o.outDir +
                                    "'/frame_*.png -layers Optimize '" + out + "'";
        if (std::system(command.c_str()) != 0)
            throw std::runtime_error("--gif: '" + command + "' failed (is ImageMagick installed?)");
        gif = "flight.gif";
    }

    std::ostringstream j;
    j << "{\"command\":\"osgclouds\",\"frames\":" << fs.frames << ",\"size\":\"" << o.width << "x" << o.height
      << "\""
      << ",\"frame_ms_median\":" << number(fs.medianMs) << ",\"frame_ms_p95\":" << number(fs.p95Ms)
      << ",\"frame_ms_max\":" << number(fs.maxMs) << ",\"frame_ms_mean\":" << number(fs.meanMs)
      << ",\"relights\":" << ls.completed << ",\"relights_started\":" << ls.started
      << ",\"relights_cancelled\":" << ls.cancelled
      << ",\"relight_ms_median\":" << number(median(c.relightMs))
      << ",\"first_light_ms\":" << number(firstLightMs)
      << ",\"max_light_age_deg\":" << number(o.maxLightAgeDeg) << ",\"light_age_max_deg\":" << number(maxAge)
      << ",\"light_waits\":" << lightWaits << ",\"light_wait_ms\":" << number(waitMs)
      << ",\"scene_build_ms\":" << number(buildMs) << ",\"gl_errors\":" << viewer->getGLErrorCount()
      << ",\"mode\":\"" << scene.getMode() << "\""
      << ",\"clouds_error\":" << jsonString(scene.getClouds()->getTechnique()->getError())
      << ",\"renderer\":" << jsonString(viewer->getGLRenderer())
      << ",\"volume\":" << jsonString(o.volumeFile.empty() ? "procedural" : o.volumeFile)
      << ",\"terrain\":" << jsonString(scene.getTerrainSource()) << ",\"terrain_m\":["
      << number(scene.getTerrainBase()) << "," << number(scene.getTerrainHeight()) << "]"
      << ",\"layer_m\":[" << number(scene.getLayerBase()) << "," << number(scene.getLayerTop()) << "]"
      << ",\"sun\":{\"date\":\"" << o.start.year << "-" << o.start.month << "-" << o.start.day
      << "\",\"lat\":" << number(o.start.latitudeDeg) << ",\"lon\":" << number(o.start.longitudeDeg)
      << ",\"start_local_h\":" << number(o.start.localHours) << ",\"hours_per_second\":" << number(o.sunSpeed)
      << "}"
      << ",\"flight\":{\"below_layer_frames\":" << c.belowFrames
      << ",\"in_layer_frames\":" << c.insideLayerFrames << ",\"above_layer_frames\":" << c.aboveFrames
      << ",\"in_cloud_frames\":" << c.inCloudFrames << "}"
      << ",\"effects_run\":{\"shadows\":" << (ls.shadowPasses > 0 ? "true" : "false")
      << ",\"shadow_passes\":" << ls.shadowPasses << ",\"shadow_receivers\":" << receivers
      << ",\"haze\":" << (scene.getHaze() ? "true" : "false")
      << ",\"detail\":" << (scene.getDetail() ? "true" : "false")
      << ",\"in_cloud\":" << (c.inCloudFrames > 0 ? "true" : "false")
      << ",\"in_cloud_frames\":" << c.inCloudFrames << ",\"night_frames\":" << c.nightFrames
      << ",\"clouds_drawn_frames\":" << c.cloudsDrawnFrames << ",\"dark_lights\":" << ls.dark
      << ",\"sun_lighting\":" << (c.nightFrames < c.frames ? "true" : "false") << "}"
      << ",\"lighting_probe\":{\"dawn_png\":\"dawn.png\",\"dawn_local_h\":" << number(probe.dawnHours)
      << ",\"dawn_elevation\":" << number(probe.dawnElevation)
      << ",\"noon_png\":\"noon.png\",\"noon_local_h\":" << number(probe.noonHours)
      << ",\"noon_elevation\":" << number(probe.noonElevation)
      << ",\"difference\":" << number(probe.difference)
      << ",\"tops_png\":\"tops.png\",\"tops_luminance\":" << number(probe.topsLuminance)
      << ",\"tops_cloud_pixels\":" << probe.topsPixels << "}"
      << ",\"gif\":" << (gif.empty() ? "null" : "\"" + gif + "\"") << ",\"pngs\":[";
    for (std::size_t i = 0; i < pngs.size(); ++i)
        j << (i ? "," : "") << "\"" << pngs[i] << "\"";
    j << "],\"png_sun\":[";
    for (std::size_t i = 0; i < sunTrack.size(); ++i)
        j << (i ? "," : "") << "[" << number(sunTrack[i].first) << "," << number(sunTrack[i].second) << "]";
    j << "]}";
    const std::string summary = o.outDir + "/summary.json";
    std::ofstream(summary) << j.str() << std::endl;
    std::cout << j.str() << std::endl;
    if (!o.quiet)
        std::fprintf(
            stderr, "osgclouds: %u frames, median %.1f ms, p95 %.1f ms, max %.1f ms, %llu relights; %s\n",
            fs.frames, fs.medianMs, fs.p95Ms, fs.maxMs, (unsigned long long)ls.completed, summary.c_str());
    return viewer->getGLErrorCount() == 0 ? 0 : 3;
}

// Frame time with and without each effect at one view (under the layer, the sun at 35 degrees),
// in interleaved rounds so the machine's drift falls on both alike.
int runCostTable(const Options& base)
{
    Options o = base;
    o.hud = false;
    DemoScene scene(o);
    osg::ref_ptr<headless::HeadlessViewer> viewer = makeViewer(scene, o);
    // A fixed view looking along the flight under the clouds, at 10:00 local in June.
    scene.update(0.0, viewer->getCamera(), true, 0.0);
    scene.setSunPaused(true);
    osg::Vec3d eye, center;
    scene.flightAt(0.3 * o.flightSeconds, eye, center);
    auto frameAt = [&](double t)
    {
        scene.update(t, viewer->getCamera(), false, 0.0);
        viewer->getCamera()->setViewMatrixAsLookAt(eye, center, osg::Vec3d(0, 0, 1));
        viewer->renderFrame(t);
        return viewer->getLastFrameMs();
    };
    waitForFirstLight(scene, *viewer, o);
    struct Effect
    {
        const char* name;
        std::function<void(bool)> set;
    };
    osgClouds::CloudNode* clouds = scene.getClouds();
    auto effect = [clouds](bool osgClouds::CloudEffects::*field)
    {
        return [clouds, field](bool on)
        {
            osgClouds::CloudEffects e = clouds->getEffects();
            e.*field = on;
            clouds->setEffects(e);
        };
    };
    std::vector<Effect> effects = {{"shadows", [&](bool on) { scene.setShadows(on); }},
                                   {"haze", [&](bool on) { scene.setHaze(on); }},
                                   {"detail", [&](bool on) { scene.setDetail(on); }},
                                   {"scene_depth", effect(&osgClouds::CloudEffects::sceneDepth)},
                                   {"ambient_sky", effect(&osgClouds::CloudEffects::ambientSky)},
                                   {"jitter", effect(&osgClouds::CloudEffects::jitter)},
                                   {"in_cloud_pass", effect(&osgClouds::CloudEffects::inCloud)}};
    const int rounds = 5, perRound = 8;
    const bool detailWas = scene.getDetail();
    std::ostringstream j;
    j << "{\"command\":\"osgclouds --cost-table\",\"size\":\"" << o.width << "x" << o.height
      << "\",\"renderer\":\"" << viewer->getGLRenderer() << "\",\"rounds\":" << rounds
      << ",\"frames_per_round\":" << perRound << ",\"effects\":[";
    double t = 0.0;
    for (std::size_t e = 0; e < effects.size(); ++e)
    {
        std::vector<double> on, off;
        const std::string name = effects[e].name;
        const bool initial = name == "in_cloud_pass" ? false : name == "detail" ? detailWas : true;
        for (int r = 0; r < rounds; ++r)
            for (int state = 0; state < 2; ++state)
            {
                effects[e].set(state == 0);
                // Settle (a new program compiles, a shadow relight lands), then time.
                for (int w = 0; w < 3; ++w)
                    frameAt(t += 0.01);
                clouds->getLightingEngine()->waitIdle(20000.0);
                for (int w = 0; w < 2; ++w)
                    frameAt(t += 0.01);
                for (int f = 0; f < perRound; ++f)
                    (state == 0 ? on : off).push_back(frameAt(t += 0.01));
            }
        effects[e].set(initial);
        const double mOn = median(on), mOff = median(off);
        j << (e ? "," : "") << "{\"effect\":\"" << effects[e].name << "\",\"frame_ms_on\":" << number(mOn)
          << ",\"frame_ms_off\":" << number(mOff) << ",\"ratio_on_off\":" << number(mOn / mOff) << "}";
        if (!o.quiet)
            std::fprintf(stderr, "osgclouds: %-14s on %.2f ms, off %.2f ms, on/off %.3f\n", effects[e].name,
                         mOn, mOff, mOn / mOff);
    }
    // The shadow pass's relight price: a relight with and without the table.
    auto relightMs = [&](bool shadows)
    {
        scene.setShadows(shadows);
        frameAt(t += 0.01);
        std::vector<double> ms;
        for (int r = 0; r < 3; ++r)
        {
            const std::uint64_t before = clouds->getLightingEngine()->getStats().completed;
            clouds->setSunDirection(osg::Vec3d(0.4 + 0.05 * r, 0.2, 0.7 + 0.02 * (shadows ? 1 : -1)));
            frameAt(t += 0.01);
            clouds->getLightingEngine()->waitIdle(60000.0);
            frameAt(t += 0.01);
            if (clouds->getLightingEngine()->getStats().completed > before)
                ms.push_back(clouds->getLightingEngine()->getStats().lastMs);
        }
        return median(ms);
    };
    scene.setSunPaused(false);
    const double withShadow = relightMs(true), without = relightMs(false);
    j << "],\"relight_ms_with_shadow_table\":" << number(withShadow)
      << ",\"relight_ms_without\":" << number(without) << ",\"gl_errors\":" << viewer->getGLErrorCount()
      << "}";
    std::cout << j.str() << std::endl;
    if (!o.outDir.empty() && osgDB::makeDirectory(o.outDir))
        std::ofstream(o.outDir + "/cost_table.json") << j.str() << std::endl;
    return 0;
}
} // namespace

int main(int argc, char** argv)
{
    osg::ArgumentParser args(&argc, argv);
    if (Options::usage(args, "osgClouds flight-trainer demo, rendered headless with OSMesa"))
        return 0;
    // OSG's messages on stderr: the summary on stdout stays clean JSON.
    osg::setNotifyHandler(new StderrNotifyHandler);
    return runGuarded(
        [&]() -> int
        {
            Options o;
            o.read(args, true);
            rejectLeftovers(args);
            if (!o.terrainOut.empty())
            {
                DemoScene scene(o); // writes the terrain as it builds it
                return 0;
            }
            return o.costTable ? runCostTable(o) : runFlight(o);
        });
}
