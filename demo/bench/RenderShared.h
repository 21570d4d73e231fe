// osgclouds_bench render, its parts shared by RenderCommand.cpp (the modes, the table, the JSON),
// RenderFrames.cpp (frames read back and compared, the view framed on the clouds) and
// RenderSunRun.cpp (the sun moving every frame, the flicker).
#ifndef OSGCLOUDS_BENCH_RENDERSHARED_H
#define OSGCLOUDS_BENCH_RENDERSHARED_H

#include "BenchCommon.h"

#include <headless/HeadlessViewer.h>

#include <osgClouds/CloudNode>
#include <osgClouds/LightingEngine>
#include <osgClouds/ProceduralCumulus>

#include <osg/BoundingBox>
#include <osg/Vec3d>

#include <chrono>
#include <limits>
#include <string>
#include <thread>
#include <vector>

namespace bench
{
namespace renderbench
{
using namespace osgClouds;

struct RenderOptions
{
    int width = 640;
    int height = 480;
    unsigned int frames = 10;
    unsigned int warmup = 2;
    std::vector<std::string> modes = CloudMode::presetNames();
    int referenceSteps = 512;
    int nx = 400, ny = 400, nz = 50;
    double elevationDeg = 30.0;
    double azimuthDeg = 40.0;
    unsigned int sunChanges = 100;
    double sunStepDeg = 0.5;
    unsigned int flickerSteps = 4;
    long long ptPaths = 1024;
    int ptWidth = 48, ptHeight = 30;
    int lightThreads = 0;
    /** Light cells per density cell and axis of every mode (LightModel::downsample); 0: the preset's. */
    int lightDownsample = 0;
    /** Overrides of the view pass of every mode but naive (NaN / -1: the preset's). */
    double stepCells = std::numeric_limits<double>::quiet_NaN();
    int skipBlock = -1;
    double earlyExit = std::numeric_limits<double>::quiet_NaN();
    int maxSteps = -1;
    long long photons = -1; // the scattered light's photons a relight, for the modes that trace them
    bool noJitter = false;
    /** Multiple-scattering octaves of the view pass (-1: the preset's) and their parameters. */
    int msOctaves = -1;
    double msEnergy = std::numeric_limits<double>::quiet_NaN();
    double msExtinction = std::numeric_limits<double>::quiet_NaN();
    double msAnisotropy = std::numeric_limits<double>::quiet_NaN();
    /** A cloud file instead of the procedural field. */
    std::string volumeFile;
    bool noTightBounds = false;
    /** llvmpipe's rasterizer threads (LP_NUM_THREADS; 0: llvmpipe's choice, one a core). */
    int renderThreads = 0;
    /** The worker's frame budget during the sun run, ms (0: unpaced; negative: automatic, the
     *  node's default: paced on a software GL). */
    double lightBudgetMs = -1.0;
    /** The relight threads' priority during the sun run. */
    LightingEngine::WorkerPriority lightPriority = LightingEngine::PRIORITY_IDLE;
    /** The bench's scene has no opaque geometry: no depth copy (CloudEffects::sceneDepth). */
    bool sceneDepth = false;
    /** Aerial perspective on the clouds (km; 0: none), every mode and its reference alike. */
    double visibilityKm = 0.0;
    /** Sub-grid detail in every mode (--detail on|off, --detail-scale M, --detail-strength S). */
    bool detail = false;
    double detailScale = 2000.0, detailStrength = 1.0;
    std::string outDir;
    bool json = false;
    bool quiet = false;
};

// A frame as premultiplied radiance and alpha, row 0 at the top.
struct FloatFrame
{
    int width = 0, height = 0;
    std::vector<float> radiance, alpha;
    bool finite = true;
};

// The bench's camera: what it looks at, from where, and its planes.
struct View
{
    osg::Vec3d eye, center;
    double fovyDeg = 45.0;
    double zNear = 10.0, zFar = 1e6;
    /** What the view was made for: "field" (the procedural field's fixed view), "clouds" (a
     *  file's cloudy cells) or "grid" (a file's grid, when no cell is cloudy). */
    std::string framed;
    /** The world box of what was framed (for a file, its occupiedBox). */
    osg::BoundingBoxd box;
};

/** The render command's options (RenderOptions.cpp); UsageError names a bad one. */
RenderOptions parseRenderOptions(osg::ArgumentParser& args);
FloatFrame readFrame(headless::HeadlessViewer& harness);
double relativeRmse(const FloatFrame& a, const FloatFrame& ref, double* coverage = nullptr);
double cloudFraction(const FloatFrame& f);
View makeView(const CloudVolume& volume, const ProceduralCumulusParams* field, double aspect);
bool writeComposite(const FloatFrame& f, const std::string& path);
// The sub-grid detail's figures (RenderDetail.cpp): a level view 2 km south of the cloudy cell
// nearest the grid's centre with 4 km of clear air south of it (framed "edge"; empty framed when
// there is none); the share of a frame's power above 1/8 of Nyquist over its cloud pixels; the
// median relative change of the coarse columns' optical depth with detail's detail settings.
View edgeView(const CloudVolume& volume);
double highFrequencyShare(const FloatFrame& f);
double columnTauChange(const CloudVolume& volume, const RenderSettings& detail);
void progress(const RenderOptions& o, const std::string& text);

// Renders until done() holds, at most timeoutSeconds; false on timeout or a failed frame.
template <class Done>
bool renderUntil(headless::HeadlessViewer& harness, Done done, double timeoutSeconds = 600.0)
{
    const auto start = std::chrono::steady_clock::now();
    for (;;)
    {
        if (!harness.renderFrame())
            return false;
        if (done())
            return true;
        if (std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count() > timeoutSeconds)
            return false;
        std::this_thread::sleep_for(std::chrono::milliseconds(5));
    }
}

struct SunRun
{
    unsigned int changes = 0;
    double stepDeg = 0.0;
    std::string priority;
    double budgetMs = 0.0; // the budget in force
    bool budgetAutomatic = false;
    bool softwareRenderer = false;
    headless::FrameStats stats;
    double maxOverMedian = std::numeric_limits<double>::quiet_NaN();
    unsigned int framesOver15 = 0;
    unsigned int uploads = 0;
    // Each frame's state: a light on its way up (slabs uploaded that frame) or one fading in.
    struct Frame
    {
        double ms = 0.0;
        bool uploading = false;
        bool blending = false;
        bool relightEnded = false; // a relight completed, was cancelled or failed during the frame
    };
    std::vector<Frame> frames;
    LightingEngine::Stats engine;
    bool caughtUp = false;
    unsigned int catchUpFrames = 0;
    double catchUpMs = 0.0;
    // Flicker: the image's relative RMS change from one sun step to the next, each frame drawn
    // with its own sun's light, against the change another photon pattern makes at one sun.
    unsigned int flickerSteps = 0;
    std::vector<double> stepChanges;
    double stepChangeMedian = std::numeric_limits<double>::quiet_NaN();
    double stepChangeMax = std::numeric_limits<double>::quiet_NaN();
    double reseedChange = std::numeric_limits<double>::quiet_NaN();
    bool flickerComplete = false;
};

SunRun runSunChanges(const RenderOptions& o, headless::HeadlessViewer& harness, CloudNode& node);
double medianOfFrames(const SunRun& s, bool uploading, bool blending);
std::vector<Json> slowFrames(const SunRun& s);

} // namespace renderbench
} // namespace bench

#endif
