// The scenes the bench holds the lighting modes to the physics on: a procedural cumulus (or a
// homogeneous slab) lit by the sun and seen from one camera, path traced once with full
// multiple scattering (the reference); then any mode is relit on it, the view pass renders it,
// and the image is compared with the path tracer over the cloud pixels. `physics` runs the
// views of its suite; `accuracy` and `render` attach the flank view's image error to their rows.
//
// The path tracer traces the medium the view pass samples (PathTracerSettings::TRILINEAR:
// extinction, albedo and lobe weights trilinear between cell centres, as GridSampler), so an
// image difference is the lighting's and the view pass's, not a difference of media.
//
// The views (PhysicsView; sun azimuth 0 is a sun toward +x, i.e. shining from +x):
//   flank  the small cloud accuracy and render use: the cumulus field on 32 x 32 x 16 cells over
//          4 km x 4 km x 2 km (125 m cells and levels), base 400 m, tops up to 1700 m, 30 %
//          coverage, field seed 2, peak extinction 0.02 1/m (a vertical column through the main
//          cloud about 9 (median) to 18 (max) optical depths); the sun 30 degrees up; the camera
//          8 km from the main cloud at azimuth -60 degrees, 150 m above the ground, looking
//          slightly up (18 degree field of view): the sunlit +x flank and the shadowed -y side, a
//          scattering angle of about 112 degrees at the image centre.
//   The suite's six, on the same field at peak extinction 0.05 1/m (a thick cumulus: the
//   cloudy columns' optical depth 22 median, 45 max; the JSON has the measured values), each
//   camera aimed at the main cloud (the extinction-weighted centre of the columns
//   within 1.2 km of the densest one, so another --seed is framed too):
//   above  from 6 km away on the sun's side, 40 degrees above the horizon, looking down at the
//          cloud across its tops (24 degree field of view), the sun 60 degrees up behind the
//          camera: the sunlit tops and the +x flank in backscatter (scattering angle about 160
//          degrees at the centre), the cloud about half the frame;
//   nadir  straight down from 8 km (22 degree field of view, image up = +y, +x to the right),
//          the sun 60 degrees up: the tops and, at their edges, the slopes down to the base;
//   side   level at the cloud's mid height from 6 km to the -y side (22 degree field of view),
//          the sun 30 degrees up from the right (+x): the lit right half, the shadowed left, a
//          scattering angle of about 90 degrees;
//   below  from the ground under the cloud's centre, straight up (80 degree field of view,
//          image up = +y, so +x, the sun's side, to the left), the sun 60 degrees up: the base,
//          every pixel cloud, lit only by light that has crossed the cloud (optical depth about
//          29 straight up);
//   sun    toward the sun: the camera 4 km from the cloud's centre on its -x side, on the line
//          to a sun 12 degrees up, so the sun is behind the cloud's centre (30 degree field of
//          view): the thick core dark, its thin edges lit by forward scattering (the silver
//          lining);
//   slab   a homogeneous slab of optical depth 30 (extinction 0.03 1/m over 1 km; 40 km x 40 km,
//          40 x 40 x 8 cells) with the field's albedo and phase (Rayleigh 5 %, Schlick 95 %),
//          seen straight down from 3 km above it (20 degree field of view: the middle 1 km of
//          it), the sun 60 degrees up; its reflectance pi L / mu0 is compared, with traceSlab's
//          flux reflectance R of the same slab beside it.
//   Neither renderer has a ground or a sky: the sun is the only light.
//
// The tracer's effort: settings.paths a pixel, or with settings.noiseTarget, rounds of fresh
// paths until its noise (noiseRelRmse below) is at most the target: 1024 a pixel first, then
// what the noise so far says is missing (it falls as one over the square root of the paths),
// 5 % more, in whole 1024s; the single-scattering control then takes kControlPaths.
//
// Measures, over the pixels the path tracer sees as cloud (the optical depth of the pixel's
// centre ray through the traced medium is at least 0.1):
//   relRmse = sqrt(mean((mode - pt)^2)) / mean(pt); it includes the path tracer's own noise,
//     whose share is noiseRelRmse = sqrt(mean(se^2)) / mean(pt) (se the per-pixel standard
//     error of the tracer's mean over its paths); relRmseMinusNoise removes it in quadrature;
//   meanRatio = mean(mode) / mean(pt), known to ratioStdError = sqrt(sum se^2) / sum pt;
//   p90Ratio = the 90th percentile of the mode's cloud pixels over the tracer's;
//   the tracer's meanRelStdError = sum se / sum pt (its typical per-pixel standard error).
// The path tracer samples each pixel's area; the view pass renders supersample^2 centre rays per
// pixel and averages them, so edges are compared like with like.
#ifndef OSGCLOUDS_BENCH_PHYSICSSCENE_H
#define OSGCLOUDS_BENCH_PHYSICSSCENE_H

#include <osgClouds/CloudEffects>
#include <osgClouds/CloudVolume>
#include <osgClouds/LightVolume>
#include <osgClouds/reference/PathTracer>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/reference/ReferenceRenderer>

#include <osg/Vec3d>
#include <osg/ref_ptr>

#include <cstddef>
#include <cstdint>
#include <functional>
#include <limits>
#include <string>
#include <vector>

namespace bench
{

/** The scenes of PhysicsScene.h's header. */
enum class PhysicsView
{
    FLANK,
    ABOVE,
    NADIR,
    SIDE,
    BELOW,
    SUN,
    SLAB
};

/** "flank", "above", "nadir", "side", "below", "sun", "slab". */
const char* physicsViewName(PhysicsView view);
/** False for an unknown name. */
bool parsePhysicsView(const std::string& name, PhysicsView& view);
/** The suite's views in its order: above, nadir, side, below, sun, slab. */
std::vector<PhysicsView> physicsSuiteViews();

/** What makePhysicsScene() builds: the view, the medium, the image, the path tracer's effort and
 *  the view pass. NaN: the view's own. */
struct PhysicsSceneSettings
{
    PhysicsView view = PhysicsView::FLANK;
    int width = 64;
    int height = 40;
    /** Path-traced paths per pixel (without a noise target). */
    std::uint64_t paths = 8192;
    /** > 0: trace rounds of paths until the tracer's noiseRelRmse is at most this, with at most
     *  maxPaths a pixel (paths is then unused). */
    double noiseTarget = 0.0;
    std::uint64_t maxPaths = 65536;
    /** The size of a noise target's rounds is a multiple of this. */
    static constexpr std::uint64_t kPathsPerRound = 1024;
    /** With a noise target, the single-scattering control's paths a pixel (a diagnostic: one
     *  scattering can be next to nothing of the light, below a thick cloud, where no count
     *  reaches a target relative to it). */
    static constexpr std::uint64_t kControlPaths = 2048;
    /** Seed of the path tracer. */
    std::uint32_t seed = 1;
    /** Seed of the cumulus field. */
    std::uint32_t fieldSeed = 2;
    /** Peak extinction sigma_t of the field, 1/m (flank 0.02, the suite's cloud views 0.05; the
     *  slab keeps its optical depth 30). */
    double peakExtinction = std::numeric_limits<double>::quiet_NaN();
    /** Single-scattering albedo everywhere (the field's own is 0.999). */
    double albedo = std::numeric_limits<double>::quiet_NaN();
    /** The sun, degrees (each view has its own; the cameras stay where they are). */
    double sunElevationDeg = std::numeric_limits<double>::quiet_NaN();
    double sunAzimuthDeg = std::numeric_limits<double>::quiet_NaN();
    /** flank: where the camera stands around the main cloud, degrees (0 = +x, the sun's side). */
    double cameraAzimuthDeg = -60.0;
    /** The medium the tracer sees in the cells (TRILINEAR: the view pass's). */
    osgClouds::PathTracerSettings::Medium medium = osgClouds::PathTracerSettings::TRILINEAR;
    /** View pass: supersample^2 centre rays per pixel, box-filtered. */
    int supersample = 2;
    /** View pass of evaluate(LightModel, ...): fixed steps per ray. */
    int steps = 256;
    /** Path tracer and view pass; 0 = every hardware thread (the results do not depend on it). */
    int threads = 0;
    /** Also trace the single-scattering control (the tracer limited to one scattering). */
    bool singleScatterControl = true;
    /** Called with a stage's name and the fraction of it done; empty: silent. */
    std::function<void(const std::string& stage, double fraction)> progress;
};

/** An image against a path-traced reference, over the cloud pixels (NaN when not measured). */
struct ImageError
{
    /** sqrt(mean((image - pt)^2)) / mean(pt), the tracer's noise included. */
    double relRmse = std::numeric_limits<double>::quiet_NaN();
    /** relRmse with the tracer's noiseRelRmse removed in quadrature (0 when noise exceeds it). */
    double relRmseMinusNoise = std::numeric_limits<double>::quiet_NaN();
    /** mean(image) / mean(pt). */
    double meanRatio = std::numeric_limits<double>::quiet_NaN();
    /** 90th percentile of the image over that of pt. */
    double p90Ratio = std::numeric_limits<double>::quiet_NaN();
    /** mean(image) over the cloud pixels. */
    double meanRadiance = std::numeric_limits<double>::quiet_NaN();
};

/** A path-traced image and what its noise amounts to over the cloud pixels. */
struct TracedReference
{
    osgClouds::ReferenceImage image;
    /** Paths a pixel traced. */
    std::uint64_t paths = 0;
    /** Sum over the cloud pixels of the radiance (kept so ratios of sums stay exact). */
    double sumRadiance = 0.0;
    double meanRadiance = 0.0;
    /** 90th percentile of the radiance over the cloud pixels. */
    double p90Radiance = 0.0;
    double meanRelStdError = 0.0;
    double noiseRelRmse = 0.0;
    double ratioStdError = 0.0;

    /** An image's error against this reference over mask. */
    ImageError compare(const std::vector<float>& radiance, const std::vector<char>& mask) const;
    /** relRmse with this reference's noise removed in quadrature. */
    double withoutNoise(double relRmse) const;
};

/** What a mode runs on the scene: its light model, the phase its lighting and view pass use, and
 *  the view pass. */
struct ModeSettings
{
    std::string name;
    osgClouds::LightModel light;
    osgClouds::CloudEffects::Phase phase = osgClouds::CloudEffects::PHASE_VOLUME;
    osgClouds::RenderSettings view;
};

/** The one place where a preset becomes a physics run: what a CloudNode in mode computes and
 *  draws (CloudNode::setMode, then getEffectiveLightModel and getEffectiveRenderSettings: the
 *  light model and the view pass with the mode's effects applied, and the effects' phase), with
 *  no ambient (the path tracer has no sky light) and no jitter, on threads threads. */
ModeSettings physicsModeSettings(const osgClouds::CloudMode& mode, int threads);

/** One lighting model on the scene. */
struct ModeImage
{
    /** The view pass's image at the scene camera's resolution. */
    osgClouds::RenderedImage image;
    /** Wall-clock time of computeLight(), milliseconds. */
    double relightMs = 0.0;
    /** Wall-clock time of the view pass (all supersample^2 rays), milliseconds. */
    double renderMs = 0.0;
    ImageError vsFull;
    /** Against the single-scattering control; NaN when the scene has none. */
    ImageError vsSingleScatter;
};

/** The scene, its path-traced references and the cloud pixels. Immutable once built. */
struct PhysicsScene
{
    /** Pixels whose centre ray has at least this optical depth count as cloud. */
    static constexpr double cloudOpticalDepth = 0.1;
    /** The slab view's optical depth and thickness, m. */
    static constexpr double slabOpticalDepth = 30.0;
    static constexpr double slabThickness = 1000.0;
    /** Paths of the slab view's traceSlab. */
    static constexpr std::uint64_t slabFluxPaths = 100000;

    PhysicsSceneSettings settings;
    /** The field (the slab view: the field whose albedo and phase the slab has). */
    osgClouds::ProceduralCumulusParams field;
    osg::ref_ptr<osgClouds::CloudVolume> volume;
    double sunElevationDeg = 0.0;
    double sunAzimuthDeg = 0.0;
    /** Unit direction toward the sun, and its cosine to the vertical. */
    osg::Vec3d sun;
    double mu0 = 1.0;
    /** What the camera sees, a line. */
    std::string description;
    osgClouds::ReferenceCamera camera;
    /** 1 for a cloud pixel, row-major as the images. */
    std::vector<char> mask;
    std::size_t cloudPixels = 0;
    /** Optical depth of each cloud pixel's centre ray, and of each cloudy vertical column, through
     *  the traced medium. */
    std::vector<double> viewDepths;
    std::vector<double> columnDepths;
    /** All orders of scattering. */
    TracedReference full;
    /** maxBounces 1; its image is empty unless settings.singleScatterControl. */
    TracedReference single;
    /** The slab view: traceSlab's flux reflectance of the same slab at the same sun (paths 0
     *  otherwise). */
    osgClouds::SlabResult slabFlux;

    bool hasSingleScatterControl() const { return !single.image.radiance.empty(); }
    /** Relights the cloud as settings says, renders it and compares; throws std::runtime_error
     *  on a refused model or view pass. The path tracer keeps the cloud's own phase: it is the
     *  physics. */
    ModeImage evaluate(const ModeSettings& mode) const;
    /** A preset: evaluate(physicsModeSettings(mode, settings.threads)). */
    ModeImage evaluate(const osgClouds::CloudMode& mode) const;
    /** model with the fixed-step view pass of settings.steps (no ambient, no jitter); phase
     *  converts the cloud's lobes for the lighting and the view pass. multipleScattering, when
     *  given, lends its view-pass octaves (msOctaves and their parameters) to the view pass. */
    ModeImage evaluate(const osgClouds::LightModel& model,
                       osgClouds::CloudEffects::Phase phase = osgClouds::CloudEffects::PHASE_VOLUME,
                       const osgClouds::RenderSettings* multipleScattering = nullptr) const;
};

/** Builds the scene and path traces it; throws std::runtime_error when a stage fails or the
 *  camera sees no cloud at that size. */
PhysicsScene makePhysicsScene(const PhysicsSceneSettings& settings);

/** A PhysicsSceneSettings::progress on stderr, each line starting with prefix: every percent on a
 *  terminal (rewriting the line), every ten percent on a line of its own otherwise (a log). */
std::function<void(const std::string& stage, double fraction)>
stageProgressPrinter(const std::string& prefix);

/** The q-quantile of v (the element at index floor(q n), clamped; NaN for none). */
double quantile(std::vector<double> v, double q);

} // namespace bench

#endif
