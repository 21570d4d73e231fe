// The flight-trainer demo's scene, shared by the windowed viewer (osgclouds) and the headless
// runner (osgclouds-headless): terrain, sky, clouds and HUD, a sun from date, time and place,
// a scripted flight below, through and above the cloud layer, and the effects the scene calls for.
#pragma once

#include <osgClouds/CloudNode>
#include <osgClouds/SolarPosition>

#include "CommandLine.h"

#include <osg/ArgumentParser>
#include <osg/Camera>
#include <osg/Group>
#include <osg/Matrixd>
#include <osg/Notify>
#include <osg/Uniform>
#include <osgText/Text>

#include <cmath>
#include <cstdio>
#include <functional>
#include <stdexcept>
#include <string>
#include <vector>

namespace demo
{

/** OSG's messages all to stderr (the standard handler puts notices on stdout, where the summary
 *  goes). */
class StderrNotifyHandler : public osg::NotifyHandler
{
public:
    void notify(osg::NotifySeverity, const char* message) override { std::fputs(message, stderr); }
};

// The command line's helpers, shared with the bench (a bad command line is a UsageError naming
// the option).
using cli::rejectLeftovers;
using cli::UsageError;

struct Options
{
    // The clouds: the built-in field, or any file the .clouds plugin or the readers take.
    std::string volumeFile;
    std::string terrainFile;
    /** --write-terrain: the terrain's geometry written to this file (any format osgDB writes,
     *  e.g. terrain.osgt for osgviewer), then the program ends. */
    std::string terrainOut;
    std::string mode = "default";
    // The sun: place, date, start time (local), speed (hours of day per simulated second).
    osgClouds::SolarTime start;
    double sunSpeed = 1.0;
    // The flight: its duration in simulated seconds (the path is scaled to it).
    double flightSeconds = 12.0;
    // Effects the scene may call for.
    bool shadows = true;
    double visibilityKm = 60.0;  // aerial perspective; 0: off
    double detailStrength = 0.0; // sub-grid detail; 0: off
    // Headless run.
    bool headless = false;
    int frames = 360;
    /** --frames was given (a window then closes after that many frames). */
    bool framesGiven = false;
    int width = 640, height = 360;
    std::string outDir = "out/demo";
    int pngEvery = 10;
    bool gif = false;
    bool costTable = false;
    /** Relight priority (LightingEngine::WorkerPriority); -1: background (nice 10). At SCHED_IDLE
     *  relights starve behind a software renderer that keeps every core busy. */
    int lightPriority = -1;
    /** Headless: before a frame whose drawn light is more than this many degrees from the sun,
     *  wait (rendering untimed frames) until the light catches up; 0: never wait (real time). */
    double maxLightAgeDeg = 4.0;
    bool hud = true;
    bool quiet = false;

    /** Reads the options from args (removing them); throws UsageError. headlessBuild: the
     *  OSMesa runner, headless whether or not --headless is given. */
    void read(osg::ArgumentParser& args, bool headlessBuild = false);
    static void describe(osg::ApplicationUsage& usage);
    /** Sets up args' usage with description; prints it and returns true on -h or --help. */
    static bool usage(osg::ArgumentParser& args, const std::string& description);
};

/** What the scene did, for the HUD and summary.json. */
struct RunCounters
{
    unsigned int frames = 0;
    unsigned int nightFrames = 0;
    unsigned int cloudsDrawnFrames = 0; // frames with a light drawn (the clouds are on screen)
    unsigned int inCloudFrames = 0;
    unsigned int belowFrames = 0, insideLayerFrames = 0, aboveFrames = 0;
    std::vector<double> relightMs;
    std::uint64_t lastCompleted = 0;
};

class DemoScene
{
public:
    /** Builds everything; throws std::runtime_error naming what could not be loaded. */
    explicit DemoScene(const Options& options);

    osg::Group* getRoot() { return _root.get(); }
    osgClouds::CloudNode* getClouds() { return _clouds.get(); }
    osg::Node* getTerrain() { return _terrain.get(); }
    const Options& getOptions() const { return _options; }

    /** Sets sun, colours, effects and (when flying) the camera for simulated time t seconds;
     *  frameMs is the last frame's time, for the HUD; count: the frame counts in getCounters(). */
    void update(double t, osg::Camera* camera, bool flyCamera, double frameMs, bool count = true);
    /** The flight's eye and look-at at time t. */
    void flightAt(double t, osg::Vec3d& eye, osg::Vec3d& center) const;
    /** The sun at time t (local hours advance at sunSpeed). */
    osgClouds::SolarPosition sunAt(double t) const;
    /** A projection for a viewport of the given aspect: fixed near and far (no near/far
     *  computation, so the sky's and the clouds' reconstruction of rays stays exact). */
    osg::Matrixd projection(double aspect) const;

    /** Toggles, as the keys do. */
    void setShadows(bool on);
    bool getShadows() const { return _shadowsOn; }
    void setHaze(bool on);
    bool getHaze() const { return _hazeOn; }
    /** The sub-grid detail at the options' strength (1 when it is 0) or none; kept through
     *  setMode(). */
    void setDetail(bool on);
    bool getDetail() const { return _detailOn; }
    void setMode(const std::string& name);
    const std::string& getMode() const { return _modeName; }
    void setSunPaused(bool paused) { _sunPaused = paused; }
    /** Shows or hides the text overlay. */
    void setHudVisible(bool on)
    {
        if (_hudCamera.valid())
            _hudCamera->setNodeMask(on ? ~0u : 0u);
    }
    /** Holds the sun at a local time of day (hours), whatever the time; NaN lets it move again. */
    void setLocalHoursOverride(double hours) { _hoursOverride = hours; }
    bool getSunPaused() const { return _sunPaused; }

    const RunCounters& getCounters() const { return _counters; }
    /** Starts the counters afresh (after the wait for the first light), keeping the relights. */
    void resetFrameCounters()
    {
        const RunCounters kept = _counters;
        _counters = RunCounters();
        _counters.relightMs = kept.relightMs;
        _counters.lastCompleted = kept.lastCompleted;
    }
    /** The cloud layer's base and top, metres (from the occupied cells). */
    double getLayerBase() const { return _layerBase; }
    double getLayerTop() const { return _layerTop; }
    double getTerrainHeight() const { return _terrainTop; }
    double getTerrainBase() const { return _terrainBase; }
    /** Where the terrain came from: "procedural", "HGT" (the weather file's ground) or the
     *  --terrain file. */
    const std::string& getTerrainSource() const { return _terrainSource; }
    double getCurrentLocalHours() const { return _localHours; }
    const osgClouds::SolarPosition& getCurrentSun() const { return _sun; }
    /** Angle between the sun of the light drawn and the current sun, degrees (180: no light). */
    double getLightAgeDeg() const;

private:
    void buildTerrain();
    void buildSky();
    void buildHud();
    void planFlight();
    double localHoursAt(double t) const;

    Options _options;
    osg::ref_ptr<osg::Group> _root;
    osg::ref_ptr<osgClouds::CloudNode> _clouds;
    osg::ref_ptr<osg::Node> _terrain;
    osg::ref_ptr<osg::Geode> _sky;
    osg::ref_ptr<osg::Camera> _hudCamera;
    osg::ref_ptr<osgText::Text> _hudText;
    osg::ref_ptr<osg::Uniform> _sunDir, _sunColor, _skyColor, _hazeColor, _hazeDensity, _invViewProj, _eye;
    osg::ref_ptr<osg::Uniform> _hazeInvScaleHeight;
    std::string _modeName;
    bool _shadowsOn = false, _hazeOn = false, _sunPaused = false, _detailOn = false;
    double _lastT = -1.0, _pauseOffset = 0.0;
    double _hoursOverride = std::nan("");
    double _layerBase = 0.0, _layerTop = 0.0, _terrainTop = 0.0, _terrainBase = 0.0;
    std::string _terrainSource;
    /** The weather file's ground per column (WrfReport::surfaceHeight); empty for other sources. */
    std::vector<float> _surfaceHeight;
    double _extent = 0.0;
    osg::Vec3d _flightStart, _flightCore, _flightEnd;
    double _localHours = 0.0;
    osgClouds::SolarPosition _sun;
    RunCounters _counters;
};

/** Runs body: its exit status, or 2 after a UsageError and 1 after any other exception, each
 *  message on stderr. */
int runGuarded(const std::function<int()>& body);

/** "YYYY-MM-DD", "HH:MM" parsing for the command line; throw UsageError naming the option. */
void parseDate(const std::string& option, const std::string& text, osgClouds::SolarTime& t);
double parseClock(const std::string& option, const std::string& text);

} // namespace demo
