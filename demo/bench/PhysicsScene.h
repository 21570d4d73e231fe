// The small cloud the bench holds the lighting modes to the physics on: one procedural cumulus,
// lit by a low sun and seen from the side, path traced once with full multiple scattering (the
// reference); then any LightModel is relit on it, the view pass renders it, and the image is
// compared with the path tracer over the cloud pixels. `physics` tabulates a few modes on it;
// `accuracy` attaches its image error to every setting of the price list.
//
// The scene (fixed, so runs compare):
//   - the procedural cumulus field on 32 x 32 x 16 cells over 4 km x 4 km x 2 km (125 m cells
//     horizontally, 125 m levels), base 400 m, tops up to 1700 m, 30 % coverage, field seed 2:
//     one main cloud about 2 km wide with smaller ones beside it;
//   - peak extinction 0.02 1/m (a 50 m mean free path at the peak): the optical depth of a
//     vertical column through the main cloud is about 9 (median) to 18 (max), of the view rays
//     through cloud about 7 (median) to 30 (90th percentile); viewDepths and columnDepths hold
//     the measured values. At the peak a cell is 2.5 optical depths thick, so the grid does not
//     resolve the sunlit skin where single scattering happens (physics' single-scattering
//     control measures what that costs); peakExtinction changes it;
//   - the field's own albedo 0.999 and phase mixture (Rayleigh 5 %, Schlick k(g = 0.85) = 0.98);
//   - the sun 30 degrees above the horizon from +x (azimuth 0); the camera 8 km from the main
//     cloud horizontally at azimuth -60 degrees (cameraAzimuthDeg), 150 m above the ground (below
//     the cloud base), looking slightly up, 18 degrees field of view: it sees the sunlit +x flank
//     and the shadowed -y side, at a scattering angle of about 112 degrees at the image centre.
//
// Measures, over the pixels the path tracer sees as cloud (the optical depth of the pixel's
// centre ray through the path tracer's medium is at least 0.1):
//   relRmse = sqrt(mean((mode - pt)^2)) / mean(pt); it includes the path tracer's own noise,
//     whose share is noiseRelRmse = sqrt(mean(se^2)) / mean(pt) (se the per-pixel standard
//     error); relRmseMinusNoise removes it in quadrature;
//   meanRatio = mean(mode) / mean(pt), known to ratioStdError = sqrt(sum se^2) / sum pt;
//   the tracer's meanRelStdError = sum se / sum pt (its typical per-pixel standard error).
// The path tracer samples each pixel's area; the view pass renders supersample^2 centre rays per
// pixel and averages them, so edges are compared like with like.
#ifndef OSGCLOUDS_BENCH_PHYSICSSCENE_H
#define OSGCLOUDS_BENCH_PHYSICSSCENE_H

#include <osgClouds/CloudEffects>
#include <osgClouds/CloudVolume>
#include <osgClouds/LightModel>
#include <osgClouds/PathTracer>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/ReferenceRenderer>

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

/** What makePhysicsScene() builds: the image, the path tracer's effort and the view pass. */
struct PhysicsSceneSettings
{
    int width = 64;
    int height = 40;
    /** Path-traced paths per pixel. */
    std::uint64_t paths = 8192;
    /** Seed of the path tracer. */
    std::uint32_t seed = 1;
    /** Peak extinction sigma_t of the field, 1/m. */
    double peakExtinction = 0.02;
    /** Where the camera stands around the main cloud, degrees (0 = +x, the sun's side). */
    double cameraAzimuthDeg = -60.0;
    /** View pass: supersample^2 centre rays per pixel, box-filtered. */
    int supersample = 2;
    /** View pass: fixed steps per ray. */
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
};

/** A path-traced image and what its noise amounts to over the cloud pixels. */
struct TracedReference
{
    osgClouds::ReferenceImage image;
    /** Sum over the cloud pixels of the radiance (kept so ratios of sums stay exact). */
    double sumRadiance = 0.0;
    double meanRadiance = 0.0;
    double meanRelStdError = 0.0;
    double noiseRelRmse = 0.0;
    double ratioStdError = 0.0;

    /** An image's error against this reference over mask. */
    ImageError compare(const std::vector<float>& radiance, const std::vector<char>& mask) const;
    /** relRmse with this reference's noise removed in quadrature. */
    double withoutNoise(double relRmse) const;
};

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
    static constexpr double sunElevationDeg = 30.0;
    static constexpr double sunAzimuthDeg = 0.0;
    /** Pixels whose centre ray has at least this optical depth count as cloud. */
    static constexpr double cloudOpticalDepth = 0.1;

    PhysicsSceneSettings settings;
    osgClouds::ProceduralCumulusParams field;
    osg::ref_ptr<osgClouds::CloudVolume> volume;
    /** Unit direction toward the sun. */
    osg::Vec3d sun;
    osgClouds::ReferenceCamera camera;
    /** 1 for a cloud pixel, row-major as the images. */
    std::vector<char> mask;
    std::size_t cloudPixels = 0;
    /** Optical depth of each cloud pixel's centre ray, and of each cloudy vertical column. */
    std::vector<double> viewDepths;
    std::vector<double> columnDepths;
    /** All orders of scattering. */
    TracedReference full;
    /** maxBounces 1; its image is empty unless settings.singleScatterControl. */
    TracedReference single;

    bool hasSingleScatterControl() const { return !single.image.radiance.empty(); }
    /** Relights the cloud with model, renders it and compares; throws std::runtime_error on a
     *  refused model. phase converts the cloud's lobes for the lighting and the view pass (the
     *  path tracer keeps the cloud's own: it is the physics). multipleScattering, when given,
     *  lends its view-pass octaves (msOctaves and their parameters) to the view pass. */
    ModeImage evaluate(const osgClouds::LightModel& model,
                       osgClouds::CloudEffects::Phase phase = osgClouds::CloudEffects::PHASE_VOLUME,
                       const osgClouds::ReferenceRenderSettings* multipleScattering = nullptr) const;
};

/** Builds the scene and path traces it; throws std::runtime_error when a stage fails or the
 *  camera sees no cloud at that size. */
PhysicsScene makePhysicsScene(const PhysicsSceneSettings& settings);

/** A PhysicsSceneSettings::progress on stderr, each line starting with prefix: every percent on a
 *  terminal (rewriting the line), every ten percent on a line of its own otherwise (a log). */
std::function<void(const std::string& stage, double fraction)>
stageProgressPrinter(const std::string& prefix);

} // namespace bench

#endif
