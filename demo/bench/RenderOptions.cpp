// osgclouds_bench render: its command line (runRender in RenderCommand.cpp).
#include "BenchCommon.h"
#include "RenderShared.h"

#include <osgClouds/CloudEffects>

namespace bench
{
namespace renderbench
{

RenderOptions parseRenderOptions(osg::ArgumentParser& args)
{
    RenderOptions o;
    std::string text;
    if (readValue(args, "--size", text))
        parseSize("--size", text, o.width, o.height);
    o.frames = unsigned(readInteger(args, "--frames", o.frames, 1, 100000));
    o.warmup = unsigned(readInteger(args, "--warmup", o.warmup, 0, 100000));
    if (readValue(args, "--modes", text))
        o.modes = splitList(text);
    o.referenceSteps = int(readInteger(args, "--reference-steps", o.referenceSteps, 1, 65536));
    o.nx = int(readInteger(args, "--nx", o.nx, 1, 2048));
    o.ny = int(readInteger(args, "--ny", o.ny, 1, 2048));
    o.nz = int(readInteger(args, "--nz", o.nz, 1, 2048));
    o.elevationDeg = readNumber(args, "--elevation", o.elevationDeg, -90.0, 90.0);
    o.azimuthDeg = readNumber(args, "--azimuth", o.azimuthDeg, -360.0, 360.0);
    o.sunChanges = unsigned(readInteger(args, "--sun-changes", o.sunChanges, 0, 1000000));
    o.sunStepDeg = readNumber(args, "--sun-step", o.sunStepDeg, 0.0, 90.0);
    o.flickerSteps = unsigned(readInteger(args, "--flicker-steps", o.flickerSteps, 0, 1000));
    o.ptPaths = readInteger(args, "--pt-paths", o.ptPaths, 0, 1LL << 40);
    if (readValue(args, "--pt-size", text))
        parseSize("--pt-size", text, o.ptWidth, o.ptHeight);
    o.lightThreads = int(readInteger(args, "--light-threads", o.lightThreads, 0, 1024));
    o.lightDownsample = int(readInteger(args, "--light-downsample", o.lightDownsample, 0, 64));
    o.stepCells = readNumber(args, "--step-cells", o.stepCells, 0.0, 1e6);
    o.msOctaves = int(readInteger(args, "--ms-octaves", o.msOctaves, 0, 8));
    o.msEnergy = readNumber(args, "--ms-energy", o.msEnergy, 1e-6, 1.0);
    o.msExtinction = readNumber(args, "--ms-extinction", o.msExtinction, 1e-6, 1.0);
    o.msAnisotropy = readNumber(args, "--ms-anisotropy", o.msAnisotropy, 1e-6, 1.0);
    o.skipBlock = int(readInteger(args, "--skip-block", o.skipBlock, 0, 64));
    o.earlyExit = readNumber(args, "--early-exit", o.earlyExit, 0.0, 1.0);
    o.maxSteps = int(readInteger(args, "--max-steps", o.maxSteps, 1, 65536));
    o.photons = readInteger(args, "--photons", o.photons, 1, 1ll << 26);
    o.noJitter = args.read("--no-jitter");
    readValue(args, "--volume", o.volumeFile);
    o.noTightBounds = args.read("--no-tight-bounds");
    if (readValue(args, "--light-budget", text))
        o.lightBudgetMs = text == "auto"
                              ? -1.0
                              : rangeChecked("--light-budget", parseNumber("--light-budget", text), 0.0, 1e6);
    o.renderThreads = int(readInteger(args, "--render-threads", o.renderThreads, 0, 64));
    if (readValue(args, "--light-priority", text))
    {
        if (text == "normal")
            o.lightPriority = LightingEngine::PRIORITY_NORMAL;
        else if (text == "background")
            o.lightPriority = LightingEngine::PRIORITY_BACKGROUND;
        else if (text == "idle")
            o.lightPriority = LightingEngine::PRIORITY_IDLE;
        else
            throw UsageError("--light-priority: unknown '" + text + "' (normal, background or idle)");
    }
    o.sceneDepth = args.read("--scene-depth");
    o.visibilityKm = readNumber(args, "--visibility", o.visibilityKm, 0.0, 1e5);
    if (readValue(args, "--detail", text))
    {
        if (text != "on" && text != "off")
            throw UsageError("--detail: '" + text + "' is neither on nor off");
        o.detail = text == "on";
    }
    o.detailScale = readNumber(args, "--detail-scale", o.detailScale, 1.0, 1e6);
    o.detailStrength = readNumber(args, "--detail-strength", o.detailStrength, 0.0, 1.0);
    readValue(args, "--out", o.outDir);
    o.json = args.read("--json");
    o.quiet = args.read("--quiet");
    rejectLeftovers(args);
    for (const std::string& m : o.modes)
    {
        CloudMode probe;
        if (!CloudMode::preset(m, probe))
            throw UsageError("--modes: unknown mode '" + m + "' (known: " + joined(CloudMode::presetNames()) +
                             ")");
    }
    return o;
}

} // namespace renderbench
} // namespace bench
