/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The view pass on the CPU. The definition of every step is in the header; this file only
// carries it out, in double precision, and checks its inputs.
#include <osgClouds/CloudDetail>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/Random>
#include <osgClouds/reference/ReferenceRenderer>

#include "common/Format.h"
#include "common/WorkerPool.h"

#include <osg/Notify>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <exception>
#include <limits>
#include <sstream>
#include <thread>

#define LC "[osgClouds::ReferenceRenderer] "

namespace osgClouds
{

namespace
{

bool finite(const osg::Vec3d& v)
{
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

// The light grid must cover exactly the density grid's box: the light volume is sampled by world
// position, and a mismatch would mean it was computed for another volume. A coarse light grid
// (LightModel::downsample) reaches the same faces up to rounding (its spacing is
// extent / cells), hence a tolerance of 1e-6 of the largest extent.
std::string boundsMismatch(const osg::BoundingBoxd& a, const osg::BoundingBoxd& b)
{
    const double extent = std::max({a.xMax() - a.xMin(), a.yMax() - a.yMin(), a.zMax() - a.zMin()});
    const double tol = 1e-6 * extent;
    for (int i = 0; i < 3; ++i)
        if (!(std::abs(a._min[i] - b._min[i]) <= tol && std::abs(a._max[i] - b._max[i]) <= tol))
        {
            static const char* axis = "xyz";
            std::ostringstream e;
            e.precision(10);
            e << "the light grid spans [" << b._min[i] << ", " << b._max[i] << "] m in " << axis[i]
              << ", the volume [" << a._min[i] << ", " << a._max[i]
              << "] m: the light volume was not computed for this volume";
            return e.str();
        }
    return std::string();
}

// The grid a sampler may be built on: a grid that fails validation (a LightVolume can be made from
// any grid) becomes the empty grid, so that nothing reads past its levels before the error is
// reported.
VolumeGrid usable(const VolumeGrid& grid)
{
    return grid.validate().empty() ? grid : VolumeGrid();
}

} // namespace

std::uint32_t viewJitterHash(std::uint32_t x, std::uint32_t y, std::uint32_t seed)
{
    return hash32(x + hash32(y + hash32(seed + 0x9e3779b9U)));
}

double viewJitterOffset(std::uint32_t x, std::uint32_t y, std::uint32_t seed)
{
    // 24 bits: every value, and the product by 2^-24, is exact in float.
    return double(viewJitterHash(x, y, seed) >> 8) * (1.0 / 16777216.0);
}

ReferenceRenderer::ReferenceRenderer(const CloudVolume& volume, const LightVolume& light,
                                     const RenderSettings& settings)
    : _volume(&volume), _light(&light), _settings(settings), _densitySampler(usable(volume.getGrid())),
      _lightSampler(usable(light.getGrid())),
      _scatteredSampler(usable(light.hasScattered() ? light.getScattered().grid : light.getGrid()))
{
    std::string error = settings.validate();
    const VolumeGrid& grid = volume.getGrid();
    const VolumeGrid& lightGrid = light.getGrid();
    if (error.empty())
    {
        const std::string g = grid.validate();
        if (!g.empty())
            error = "volume: " + g;
        else if (volume.getExtinction().size() != grid.voxelCount() ||
                 volume.getAlbedo().size() != grid.voxelCount() ||
                 volume.getPhaseWeights().size() != grid.voxelCount() * std::size_t(volume.getLobes().count))
            error = "volume: fields do not match the grid (was it made by CloudVolume::create?)";
    }
    if (error.empty())
    {
        const std::string g = lightGrid.validate();
        if (!g.empty())
            error = "light volume: " + g;
        else if (light.getRadiance().size() != lightGrid.voxelCount())
            error = "light volume: " + std::to_string(light.getRadiance().size()) + " radiance values for " +
                    std::to_string(lightGrid.voxelCount()) + " light cells";
        else if ((grid.voxelCount() == 0) != (lightGrid.voxelCount() == 0))
            error = "light volume: one of the volume and the light grid is empty, the other is not";
        else if (grid.voxelCount() > 0)
        {
            const std::string m = boundsMismatch(grid.bounds(), lightGrid.bounds());
            if (!m.empty())
                error = "light volume: " + m;
        }
    }
    if (error.empty() && light.hasScattered())
    {
        const ScatteredLight& sc = light.getScattered();
        const std::string g = sc.grid.validate();
        if (!g.empty())
            error = "scattered light: " + g;
        else if (sc.moments.size() != sc.grid.voxelCount() * 4 * ScatteredLight::kBlocks)
            error = "scattered light: " + std::to_string(sc.moments.size()) + " values for " +
                    std::to_string(sc.grid.voxelCount()) + " cells (" +
                    std::to_string(4 * ScatteredLight::kBlocks) + " a cell)";
        else if (grid.voxelCount() > 0)
        {
            const std::string m = boundsMismatch(grid.bounds(), sc.grid.bounds());
            if (!m.empty())
                error = "scattered light: " + m;
        }
    }
    _sun = light.getSunDirection();
    if (error.empty() && (!finite(_sun) || !(_sun.length() > 0.0)))
        error = "light volume: its sun direction is not finite and non-zero";
    if (!error.empty())
    {
        _error = "ReferenceRenderer: " + error;
        OSG_WARN << LC << _error << std::endl;
        return;
    }
    _sun.normalize();
    _hasScattered = light.hasScattered() && grid.voxelCount() > 0;
    _lobeSpreadG = lobeSpreadG(volume.getLobes().kind, volume.getLobes().param);
    _box = grid.bounds();
    _localOrigin = grid.origin + osg::Vec3d(0.0, 0.0, grid.zLevels.empty() ? 0.0 : grid.zLevels.front());
    _invSpacing = osg::Vec3d(1.0 / grid.dx, 1.0 / grid.dy,
                             grid.nz > 0 ? grid.nz / (grid.zLevels.back() - grid.zLevels.front()) : 0.0);
    if (settings.tightBounds)
    {
        // 1. The occupied box; none (no cell with extinction) leaves an invalid box: every ray misses.
        const osg::BoundingBoxd occupied = occupiedBox(volume);
        _box = occupied.valid()
                   ? osg::BoundingBoxd(occupied._min + _localOrigin, occupied._max + _localOrigin)
                   : osg::BoundingBoxd();
    }
    if (settings.skipEmpty)
        _emptySpace = EmptySpaceGrid::build(volume, settings.skipBlock);
    _detailInvCore = detailInverseCore(volume.getMaxExtinction());
}

namespace
{
// 2. The steps of a ray of length metres inside the box, crossing cellsPerMetre cells a metre on
// its fastest axis.
int viewStepCount(const RenderSettings& settings, double length, double cellsPerMetre)
{
    if (!(settings.stepCells > 0.0))
        return settings.steps;
    const double n = std::ceil(length * cellsPerMetre / settings.stepCells - 1.0 / 256.0);
    return n >= double(settings.steps) ? settings.steps : std::max(1, int(n));
}
} // namespace

ReferenceRenderer::~ReferenceRenderer() {}

ViewRayResult ReferenceRenderer::marchRay(const osg::Vec3d& origin, const osg::Vec3d& dir, double offset,
                                          double tScene, double pixelAngle) const
{
    ViewRayResult r;
    if (!_error.empty() || !_box.valid())
        return r;

    // 1. The box, by the slab method, t >= 0.
    double t0 = 0.0, t1 = std::numeric_limits<double>::infinity();
    for (int a = 0; a < 3; ++a)
    {
        if (dir[a] == 0.0)
        {
            if (!(origin[a] >= _box._min[a] && origin[a] <= _box._max[a]))
                return r;
            continue;
        }
        double ta = (_box._min[a] - origin[a]) / dir[a];
        double tb = (_box._max[a] - origin[a]) / dir[a];
        if (ta > tb)
            std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    t1 = std::min(t1, tScene);
    if (!(t1 > t0))
        return r;
    r.hit = true;
    r.t0 = t0;
    r.t1 = t1;

    const CloudVolume& volume = *_volume;
    const PhaseLobes& lobes = volume.getLobes();
    const float* sigmaField = volume.getExtinction().data();
    const float* albedoField = volume.getAlbedo().data();
    const float* weightField = volume.getPhaseWeights().data();
    const float* lightField = _light->getLogRadiance().data(); // 5. interpolated as ln
    const float* scatteredField = _hasScattered ? _light->getScattered().moments.data() : nullptr;
    const float* scatteredFlights = _hasScattered ? _light->getScattered().flights() : nullptr;
    const glm::dvec3 beam(-_sun.x(), -_sun.y(), -_sun.z());
    optics::PhaseMixture mixture;
    mixture.kind = lobes.kind;
    mixture.param = lobes.param;
    mixture.beta = glm::dvec4(0.0);
    const double cosTheta = optics::cloudsClampCos(_sun * dir);
    const double ambient = _settings.ambient;
    const int msOctaves = _settings.msOctaves;
    const double kInv4Pi = 1.0 / (4.0 * M_PI);
    const double exitBelow = _settings.earlyExitTransmittance;
    const double hazeDensity = _settings.hazeDensity;       // 9.
    const double detailStrength = _settings.detailStrength; // 10.
    const double detailInvScale = 1.0 / _settings.detailScale;
    const double detailFeature = _settings.detailFeatureSize();
    const DetailNoise& noise = DetailNoise::instance();
    const double hazeInvHeight = _settings.hazeInvScaleHeight();

    // 2. n steps, each sampled at t0 + (i + offset) dt.
    const int n =
        viewStepCount(_settings, t1 - t0,
                      std::max({std::abs(dir.x()) * _invSpacing.x(), std::abs(dir.y()) * _invSpacing.y(),
                                std::abs(dir.z()) * _invSpacing.z()}));
    const double dt = (t1 - t0) / double(n);
    const bool skip = !_emptySpace.maxExtinction.empty();
    const osg::Vec3d originLocal = origin - _localOrigin;
    double T = 1.0, radiance = 0.0, haze = 0.0;
    double cellEnd = -1.0; // 8. where the ray leaves the last macro cell looked up
    int i = 0, marched = 0;
    int scatteredNext = 0; // 5c. the hold's end
    glm::dvec4 heldValues(0.0);
    while (i < n)
    {
        const double t = t0 + (double(i) + offset) * dt;
        const osg::Vec3d p = origin + dir * t;
        if (skip && t >= cellEnd)
        {
            // 8. Entering a macro cell: an empty one is jumped over.
            int mi, mj, mk;
            _emptySpace.cellOf(originLocal + dir * t, mi, mj, mk);
            cellEnd = _emptySpace.exitDistance(originLocal, dir, mi, mj, mk);
            if (_emptySpace.maxExtinction[_emptySpace.index(mi, mj, mk)] == 0.0f)
            {
                const double next = std::ceil((cellEnd - t0) / dt - offset);
                i = next >= double(n) ? n : std::max(i + 1, int(next));
                continue;
            }
        }
        const int stepIndex = i;
        ++i;
        ++marched;
        double sigma = double(_densitySampler.sample(sigmaField, p));
        if (detailStrength > 0.0 && sigma > 0.0)
        {
            // 10. The detail noise on the coarse extinction, faded by the pixel's footprint.
            const double fade =
                pixelAngle > 0.0 ? optics::cloudsDetailFade(t * pixelAngle, detailFeature) : 1.0;
            sigma *= optics::cloudsDetailFactor(sigma, noise.sample((p - _localOrigin) * detailInvScale),
                                                detailStrength * fade, _detailInvCore);
        }
        if (!(sigma > 0.0))
            continue;
        const double Ts = std::exp(-sigma * dt);
        const double albedo = double(_densitySampler.sample(albedoField, p));
        for (int l = 0; l < lobes.count; ++l)
            mixture.beta[l] = double(_densitySampler.sample(weightField, p, lobes.count, l));
        const double phase = optics::phaseMixture(mixture, cosTheta);
        const double light = optics::cloudsLightFromLog(double(_lightSampler.sample(lightField, p)));
        // 5b. Octaves of multiple scattering.
        double sun = phase * light;
        double a = 1.0, b = 1.0, c = 1.0;
        for (int o = 0; o < msOctaves; ++o)
        {
            a *= _settings.msEnergy;
            b *= _settings.msExtinction;
            c *= _settings.msAnisotropy;
            sun += a * (c * phase + (1.0 - c) * kInv4Pi) * std::pow(light, b);
        }
        // 5c. The scattered light's in-scattering.
        if (_hasScattered)
        {
            if (stepIndex >= scatteredNext)
            {
                glm::dvec4 m, fl;
                for (int q = 0; q < 4; ++q)
                {
                    m[q] = double(_scatteredSampler.sample(scatteredField, p, 4, q));
                    fl[q] = double(_scatteredSampler.sample(scatteredFlights, p, 4, q));
                }
                heldValues = optics::cloudsScatteredLobes(m, fl, beam, glm::dvec3(dir.x(), dir.y(), dir.z()),
                                                          lobes.kind, lobes.param, _lobeSpreadG);
                scatteredNext = stepIndex + _settings.scatteredEvery;
            }
            sun += optics::phaseMixtureOfValues(mixture.beta, heldValues);
        }
        const double S = albedo * (sun + ambient);
        if (hazeDensity > 0.0)
        {
            // 9. The air in front of the sample: its share of the step's coverage.
            const double w = T * (1.0 - Ts);
            const double air =
                std::exp(-optics::cloudsHazeDepth(hazeDensity, hazeInvHeight, origin.z(), p.z(), t));
            radiance += w * air * S;
            haze += w * (1.0 - air);
        }
        else
            radiance += T * (1.0 - Ts) * S;
        T *= Ts;
        if (T < exitBelow)
            break;
    }
    r.radiance = radiance;
    r.haze = haze;
    r.transmittance = T;
    r.alpha = 1.0 - T;
    r.steps = marched;
    return r;
}

double ReferenceRenderer::pixelOffset(int x, int y) const
{
    return _settings.jitter ? viewJitterOffset(std::uint32_t(x), std::uint32_t(y), _settings.jitterSeed)
                            : 0.5;
}

RenderedImage ReferenceRenderer::render(const ReferenceCamera& camera,
                                        const std::vector<double>* sceneDistance) const
{
    const auto start = std::chrono::steady_clock::now();
    RenderedImage image;
    std::string error = _error;
    if (error.empty())
    {
        const std::string c = camera.validate();
        if (!c.empty())
            error = "ReferenceRenderer: " + c;
        else if (sceneDistance &&
                 sceneDistance->size() != std::size_t(camera.width) * std::size_t(camera.height))
            error = "ReferenceRenderer: sceneDistance has " + std::to_string(sceneDistance->size()) +
                    " values for " + std::to_string(camera.width) + " x " + std::to_string(camera.height) +
                    " pixels";
    }
    if (!error.empty())
    {
        image.error = error;
        if (error != _error)
        {
            OSG_WARN << LC << error << std::endl;
        }
        return image;
    }

    image.width = camera.width;
    image.height = camera.height;
    const std::size_t pixels = std::size_t(camera.width) * std::size_t(camera.height);
    image.radiance.assign(pixels, 0.0f);
    image.alpha.assign(pixels, 0.0f);
    image.haze.assign(pixels, 0.0f);
    // 10. The angle a pixel subtends (rows): 2 tan(fovy / 2) / height.
    const double pixelAngle = 2.0 * std::tan(camera.fovyDeg * M_PI / 360.0) / double(camera.height);

    // Rows are handed out one at a time; every pixel is a function of (x, y) alone, so the image
    // is the same for any thread count and any order.
    parallelFor(_settings.threads, camera.height,
                [&](int y)
                {
                    for (int x = 0; x < camera.width; ++x)
                    {
                        const std::size_t k = std::size_t(y) * std::size_t(camera.width) + std::size_t(x);
                        const ViewRayResult r = marchRay(
                            camera.eye, camera.rayDirection(x, y), pixelOffset(x, y),
                            sceneDistance ? (*sceneDistance)[k] : std::numeric_limits<double>::infinity(),
                            pixelAngle);
                        image.radiance[k] = float(r.radiance);
                        image.alpha[k] = float(r.alpha);
                        image.haze[k] = float(r.haze);
                    }
                });
    image.ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
    return image;
}

RenderedImage renderReference(const CloudVolume& volume, const LightVolume& light,
                              const ReferenceCamera& camera, const RenderSettings& settings)
{
    osg::ref_ptr<ReferenceRenderer> renderer = new ReferenceRenderer(volume, light, settings);
    return renderer->render(camera);
}

} // namespace osgClouds
