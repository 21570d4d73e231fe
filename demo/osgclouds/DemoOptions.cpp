// The demo's command line (Options, DemoScene.h) and its guard: see DemoScene.h.
#include "DemoScene.h"

#include <osgClouds/LightingEngine>

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <iostream>
#include <sstream>

namespace demo
{

namespace
{
struct Place
{
    const char* name;
    double lat, lon, utcOffset;
};
// A few airfields' cities for --place; anything else by --lat --lon --utc-offset.
const Place kPlaces[] = {{"nanjing", 32.06, 118.80, 8.0},   {"beijing", 39.90, 116.40, 8.0},
                         {"toulouse", 43.60, 1.44, 1.0},    {"denver", 39.74, -104.99, -7.0},
                         {"seattle", 47.61, -122.33, -8.0}, {"lhasa", 29.65, 91.17, 8.0}};

// Value noise on a lattice (hash of the corner), smoothly interpolated; fBm of 6 octaves in [0, 1].
} // namespace

int runGuarded(const std::function<int()>& body)
{
    try
    {
        return body();
    }
    catch (const UsageError& e)
    {
        std::fprintf(stderr, "osgclouds: %s\n", e.what());
        return 2;
    }
    catch (const std::exception& e)
    {
        std::fprintf(stderr, "osgclouds: %s\n", e.what());
        return 1;
    }
}

void parseDate(const std::string& option, const std::string& text, osgClouds::SolarTime& t)
{
    int y = 0, m = 0, d = 0;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%d-%d-%d%c", &y, &m, &d, &tail) != 3)
        throw UsageError(option + ": '" + text + "' is not a date YYYY-MM-DD");
    osgClouds::SolarTime probe = t;
    probe.year = y;
    probe.month = m;
    probe.day = d;
    const std::string error = probe.validate();
    if (!error.empty())
        throw UsageError(option + ": " + error);
    t = probe;
}

double parseClock(const std::string& option, const std::string& text)
{
    int h = 0, m = 0;
    char tail = 0;
    if (std::sscanf(text.c_str(), "%d:%d%c", &h, &m, &tail) != 2 || h < 0 || h > 23 || m < 0 || m > 59)
        throw UsageError(option + ": '" + text + "' is not a time HH:MM");
    return h + m / 60.0;
}

void Options::describe(osg::ApplicationUsage& u)
{
    u.addCommandLineOption(
        "--volume <file>",
        "clouds from a file (.nc WRF, .vdb OpenVDB, <x>.clouds, .osgt); default: the built-in field");
    u.addCommandLineOption("--terrain <file>", "terrain from a file (default: a procedural heightfield)");
    u.addCommandLineOption(
        "--write-terrain <file>",
        "write the terrain's geometry (e.g. terrain.osgt, for osgviewer beside the clouds) and exit");
    u.addCommandLineOption("--mode <name>",
                           "naive, default, octaves, rtrc, cvvr or paper (default: default)");
    u.addCommandLineOption("--place <name>", "nanjing (default), beijing, toulouse, denver, seattle, lhasa");
    u.addCommandLineOption("--lat <deg> --lon <deg> --utc-offset <h>", "a place by coordinates");
    u.addCommandLineOption("--date <YYYY-MM-DD>", "the day (default 2026-06-21)");
    u.addCommandLineOption("--time <HH:MM>", "local time at the start (default 05:00)");
    u.addCommandLineOption(
        "--sun-speed <h/s>",
        "hours of day per simulated second (default: headless, 16 h over the flight; a window, 1/60)");
    u.addCommandLineOption("--flight-seconds <s>", "simulated seconds of the scripted flight (default 12)");
    u.addCommandLineOption("--visibility <km>", "distance haze; 0 turns it off (default 60)");
    u.addCommandLineOption(
        "--detail <0..1>",
        "sub-grid detail noise on the clouds, its strength (default 0: off, not compiled in)");
    u.addCommandLineOption("--no-shadows", "no cloud shadows on the terrain (no shadow receiver)");
    u.addCommandLineOption("--no-hud", "no text overlay");
    u.addCommandLineOption("--headless", "render with OSMesa (also when there is no display)");
    u.addCommandLineOption("--frames <n>",
                           "frames to render (headless: default 360; a window closes after them when given)");
    u.addCommandLineOption("--size <WxH>", "window or frame size (default 640x360)");
    u.addCommandLineOption("--out <dir>", "headless: PNG frames and summary.json (default out/demo)");
    u.addCommandLineOption("--png-every <n>", "headless: write every n-th frame (default 10; 0: none)");
    u.addCommandLineOption("--gif", "headless: also an animated GIF of the flight (ImageMagick's convert)");
    u.addCommandLineOption("--max-light-age <deg>",
                           "headless: wait for the lighting when the drawn light is further from the sun "
                           "(default 4; 0: real time, never wait)");
    u.addCommandLineOption("--light-priority <p>",
                           "relights at idle, background (default: nice 10) or normal priority");
    u.addCommandLineOption("--cost-table", "headless: frame time with and without each effect, then exit");
    u.addCommandLineOption("--quiet", "no progress on stderr");
}

bool Options::usage(osg::ArgumentParser& args, const std::string& description)
{
    osg::ApplicationUsage* u = args.getApplicationUsage();
    u->setApplicationName(args.getApplicationName());
    u->setDescription(description);
    u->setCommandLineUsage(args.getApplicationName() + " [options]");
    describe(*u);
    if (!args.read("-h") && !args.read("--help"))
        return false;
    u->write(std::cout);
    return true;
}

void Options::read(osg::ArgumentParser& args, bool headlessBuild)
{
    cli::readValue(args, "--volume", volumeFile);
    cli::readValue(args, "--terrain", terrainFile);
    cli::readValue(args, "--write-terrain", terrainOut);
    cli::readValue(args, "--mode", mode);
    osgClouds::CloudMode probe;
    if (!osgClouds::CloudMode::preset(mode, probe))
        throw UsageError("--mode: unknown mode '" + mode + "' (naive, default, octaves, rtrc, cvvr, paper)");
    start.year = 2026;
    start.month = 6;
    start.day = 21;
    start.localHours = 5.0;
    start.latitudeDeg = kPlaces[0].lat;
    start.longitudeDeg = kPlaces[0].lon;
    start.utcOffsetHours = kPlaces[0].utcOffset;
    std::string place;
    if (cli::readValue(args, "--place", place))
    {
        const Place* found = nullptr;
        for (const Place& p : kPlaces)
            if (place == p.name)
                found = &p;
        if (!found)
            throw UsageError("--place: unknown place '" + place +
                             "' (nanjing, beijing, toulouse, denver, seattle, lhasa)");
        start.latitudeDeg = found->lat;
        start.longitudeDeg = found->lon;
        start.utcOffsetHours = found->utcOffset;
    }
    start.latitudeDeg = cli::readNumber(args, "--lat", start.latitudeDeg, -90.0, 90.0);
    start.longitudeDeg = cli::readNumber(args, "--lon", start.longitudeDeg, -180.0, 180.0);
    start.utcOffsetHours = cli::readNumber(args, "--utc-offset", start.utcOffsetHours, -14.0, 14.0);
    std::string text;
    if (cli::readValue(args, "--date", text))
        parseDate("--date", text, start);
    if (cli::readValue(args, "--time", text))
        start.localHours = parseClock("--time", text);
    flightSeconds = cli::readNumber(args, "--flight-seconds", flightSeconds, 1.0, 1e5);
    // A recording is a time-lapse of the day over the flight; a window runs a minute of day a
    // second, slow enough for the relights to follow on a software renderer.
    headless = headlessBuild || args.find("--headless") >= 0;
    sunSpeed = cli::readNumber(args, "--sun-speed", headless ? 16.0 / flightSeconds : 1.0 / 60.0, 0.0, 1e4);
    visibilityKm = cli::readNumber(args, "--visibility", visibilityKm, 0.0, 1e4);
    detailStrength = cli::readNumber(args, "--detail", detailStrength, 0.0, 1.0);
    shadows = !args.read("--no-shadows");
    hud = !args.read("--no-hud");
    headless = args.read("--headless") || headlessBuild;
    framesGiven = args.find("--frames") >= 0;
    frames = int(cli::readInteger(args, "--frames", frames, 1, 1000000));
    if (cli::readValue(args, "--size", text))
        cli::parseSize("--size", text, width, height, 16, 8192);
    cli::readValue(args, "--out", outDir);
    pngEvery = int(cli::readInteger(args, "--png-every", pngEvery, 0, 1000000));
    gif = args.read("--gif");
    costTable = args.read("--cost-table");
    maxLightAgeDeg = cli::readNumber(args, "--max-light-age", maxLightAgeDeg, 0.0, 180.0);
    if (cli::readValue(args, "--light-priority", text))
    {
        if (text == "idle")
            lightPriority = osgClouds::LightingEngine::PRIORITY_IDLE;
        else if (text == "background")
            lightPriority = osgClouds::LightingEngine::PRIORITY_BACKGROUND;
        else if (text == "normal")
            lightPriority = osgClouds::LightingEngine::PRIORITY_NORMAL;
        else
            throw UsageError("--light-priority: '" + text + "' is not idle, background or normal");
    }
    quiet = args.read("--quiet");
}

// ---------------------------------------------------------------------------------------------

} // namespace demo
