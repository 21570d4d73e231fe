// osgclouds: the flight-trainer demo in a window. The scripted flight or a terrain manipulator
// ('f'), OSG's statistics ('s'), screenshots ('c'), and keys for the mode ('m'), shadows ('1'),
// haze ('2'), ambient sky ('3'), jitter ('4'), multiple scattering ('5'), pausing the sun ('p') and
// its speed ('+', '-'). With --headless, or without a display, it runs osgclouds-headless (the
// OSMesa build of the same scene, installed beside it) with the same arguments.
#include "DemoScene.h"

#include <osg/ArgumentParser>
#include <osgGA/TerrainManipulator>
#include <osgViewer/Viewer>
#include <osgViewer/ViewerEventHandlers>

#include <chrono>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <sstream>
#include <string>
#include <unistd.h>
#include <vector>

#include <osgClouds/LightingEngine>

namespace
{
using namespace demo;

// The headless runner beside this executable, given the original arguments.
int runHeadless(int argc, char** argv)
{
    char self[4096];
    const ssize_t n = readlink("/proc/self/exe", self, sizeof(self) - 1);
    std::string dir = ".";
    if (n > 0)
    {
        self[n] = 0;
        dir = std::string(self);
        dir = dir.substr(0, dir.rfind('/'));
    }
    const std::string headless = dir + "/osgclouds-headless";
    std::vector<char*> args;
    args.push_back(const_cast<char*>(headless.c_str()));
    for (int i = 1; i < argc; ++i)
        args.push_back(argv[i]);
    args.push_back(nullptr);
    execv(headless.c_str(), args.data());
    std::fprintf(stderr, "osgclouds: cannot run %s: %s\n", headless.c_str(), std::strerror(errno));
    return 1;
}

class DemoKeys : public osgGA::GUIEventHandler
{
public:
    DemoKeys(DemoScene& scene, bool& fly) : _scene(scene), _fly(fly) {}

    bool handle(const osgGA::GUIEventAdapter& ea, osgGA::GUIActionAdapter&) override
    {
        if (ea.getEventType() != osgGA::GUIEventAdapter::KEYDOWN)
            return false;
        static const std::vector<std::string> modes = osgClouds::CloudMode::presetNames();
        osgClouds::CloudNode* clouds = _scene.getClouds();
        osgClouds::CloudEffects e = clouds->getEffects();
        switch (ea.getKey())
        {
        case 'm':
            _mode = (_mode + 1) % int(modes.size());
            _scene.setMode(modes[_mode]);
            return true;
        case '1':
            _scene.setShadows(!_scene.getShadows());
            return true;
        case '2':
            _scene.setHaze(!_scene.getHaze());
            return true;
        case '3':
            e.ambientSky = !e.ambientSky;
            break;
        case '4':
            e.jitter = !e.jitter;
            break;
        case '5':
            e.multipleScattering = !e.multipleScattering;
            break;
        case 'p':
            _scene.setSunPaused(!_scene.getSunPaused());
            return true;
        case 'f':
            _fly = !_fly;
            return true;
        default:
            return false;
        }
        clouds->setEffects(e);
        return true;
    }

private:
    DemoScene& _scene;
    bool& _fly;
    int _mode = 1;
};
} // namespace

int main(int argc, char** argv)
{
    osg::ArgumentParser args(&argc, argv);
    if (Options::usage(args, "osgClouds flight-trainer demo: terrain, sky and clouds under a moving sun"))
        return 0;
    // No display, or asked for: the OSMesa build.
    const char* display = std::getenv("DISPLAY");
    bool wantHeadless = false;
    for (int i = 1; i < argc; ++i)
        wantHeadless =
            wantHeadless || std::string(argv[i]) == "--headless" || std::string(argv[i]) == "--cost-table";
    if (wantHeadless || !display || !*display)
    {
        if (!wantHeadless)
            std::fprintf(stderr, "osgclouds: no display; rendering headless\n");
        return runHeadless(argc, argv);
    }
    osg::setNotifyHandler(new StderrNotifyHandler);
    return runGuarded(
        [&]() -> int
        {
            Options o;
            o.read(args);
            osgViewer::Viewer viewer(args);
            rejectLeftovers(args);
            std::fprintf(stderr, "osgclouds: building the scene...\n");
            DemoScene scene(o);
            if (!o.terrainOut.empty())
                return 0; // the terrain is written
            viewer.setSceneData(scene.getRoot());
            viewer.setUpViewInWindow(50, 50, o.width, o.height);
            osg::Camera* camera = viewer.getCamera();
            camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
            camera->setProjectionMatrix(scene.projection(double(o.width) / double(o.height)));
            bool fly = true;
            osg::ref_ptr<osgGA::TerrainManipulator> manipulator = new osgGA::TerrainManipulator;
            viewer.setCameraManipulator(manipulator.get(), false);
            viewer.addEventHandler(new osgViewer::StatsHandler);
            viewer.addEventHandler(new osgViewer::ScreenCaptureHandler);
            viewer.addEventHandler(new DemoKeys(scene, fly));
            viewer.realize();
            // The manipulator starts where the flight does.
            osg::Vec3d eye, center;
            scene.flightAt(0.0, eye, center);
            manipulator->setTransformation(eye, center, osg::Vec3d(0, 0, 1));
            double frameMs = 0.0;
            int frame = 0;
            double sumMs = 0.0;
            while (!viewer.done() && !(o.framesGiven && frame >= o.frames))
            {
                const auto start = std::chrono::steady_clock::now();
                viewer.advance();
                viewer.eventTraversal();
                const double t = std::fmod(viewer.getFrameStamp()->getSimulationTime(), o.flightSeconds);
                if (!fly)
                    camera->setViewMatrix(manipulator->getInverseMatrix());
                scene.update(t, camera, fly, frameMs);
                viewer.updateTraversal();
                if (fly)
                {
                    scene.flightAt(t, eye, center);
                    camera->setViewMatrixAsLookAt(eye, center, osg::Vec3d(0, 0, 1));
                }
                else
                    camera->setViewMatrix(manipulator->getInverseMatrix());
                viewer.renderingTraversals();
                frameMs = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start)
                              .count();
                sumMs += frameMs;
                ++frame;
            }
            const osgClouds::LightingEngine::Stats stats = scene.getClouds()->getLightingEngine()->getStats();
            std::printf("{\"command\":\"osgclouds\",\"window\":true,\"frames\":%d,\"frame_ms_mean\":%.3f,"
                        "\"relights\":%llu,\"lit\":%s}\n",
                        frame, frame ? sumMs / frame : 0.0, (unsigned long long)stats.completed,
                        scene.getClouds()->getUploadedGeneration() > 0 ? "true" : "false");
            return 0;
        });
}
