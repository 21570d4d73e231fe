/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudNode>
#include <osgClouds/CloudShadows>
#include <osgClouds/CloudTechnique>
#include <osgClouds/LightVolume>
#include <osgClouds/LightingEngine>

#include "common/Refuse.h"

#include <osg/Notify>
#include <osgUtil/CullVisitor>
#include <osgUtil/GLObjectsVisitor>

#include <algorithm>
#include <cmath>
#include <limits>

#define LC "[osgClouds::CloudNode] "

namespace osgClouds
{

CloudNode::CloudNode() : _sunDirection(0.0, 0.0, 1.0), _sunDirty(true)
{
    _engine = new LightingEngine(getEffectiveLightModel());
    _technique = new CloudTechnique;
    applyViewEffects();
    // The update traversal must reach this node even without children that need it.
    setNumChildrenRequiringUpdateTraversal(getNumChildrenRequiringUpdateTraversal() + 1);
}

CloudNode::CloudNode(const CloudNode& rhs, const osg::CopyOp& copyop)
    : osg::Group(rhs, copyop), _volume(rhs._volume), _effects(rhs._effects), _lightModel(rhs._lightModel),
      _sunDirection(rhs._sunDirection), _renderSettings(rhs._renderSettings),
      _volumeDirty(rhs._volume.valid()), _modelDirty(false), _sunDirty(true), _sunColor(rhs._sunColor),
      _skyColor(rhs._skyColor), _nightElevationDeg(rhs._nightElevationDeg)
{
    // A worker thread and GL objects are never shared: the copy lights and draws on its own,
    // starting from the same volume, model and sun.
    _engine = new LightingEngine(getEffectiveLightModel());
    _technique = new CloudTechnique;
    _technique->setColors(_sunColor, _skyColor);
    _technique->setHazeColor(rhs.getHazeColor());
    applyViewEffects();
    // osg::Group's copy constructor has counted the children; this node needs update itself.
    setNumChildrenRequiringUpdateTraversal(getNumChildrenRequiringUpdateTraversal() + 1);
}

CloudNode::~CloudNode() {}

void CloudNode::setVolume(const CloudVolume* volume)
{
    if (_volume == volume)
        return;
    _volume = volume;
    _volumeDirty = true;
    dirtyBound();
}

void CloudNode::setLightModel(const LightModel& model)
{
    if (!acceptedOrWarned(model, LC, "light model"))
        return;
    _lightModel = model;
    _modelDirty = true;
}

void CloudNode::setSunDirection(const osg::Vec3d& direction)
{
    if (!(std::isfinite(direction.x()) && std::isfinite(direction.y()) && std::isfinite(direction.z())) ||
        direction.length2() <= 0.0)
    {
        OSG_WARN << LC << "sun direction (" << direction.x() << ", " << direction.y() << ", " << direction.z()
                 << ") is not usable, keeping the previous one" << std::endl;
        return;
    }
    // Normalised here, once: the engine, the lights and the shadows see this unit vector. A vector
    // already of unit length (within rounding) is kept bit for bit, so that a node read back from
    // a file has the sun it was written with.
    const double length = direction.length();
    const osg::Vec3d unit = std::abs(length - 1.0) <= 4.0 * std::numeric_limits<double>::epsilon()
                                ? direction
                                : direction / length;
    if (unit == _sunDirection)
        return;
    _sunDirection = unit;
    _sunDirty = true;
}

void CloudNode::setRenderSettings(const RenderSettings& settings)
{
    // The haze is the scene's atmosphere, setHaze()'s alone: settings (or a mode) never change it.
    RenderSettings s = settings;
    s.hazeDensity = _renderSettings.hazeDensity;
    s.hazeScaleHeight = _renderSettings.hazeScaleHeight;
    if (!acceptedOrWarned(s, LC, "render settings"))
        return;
    _renderSettings = s;
    applyViewEffects();
}

void CloudNode::setEffects(const CloudEffects& effects)
{
    if (effects == _effects)
        return;
    const bool phaseChanged = effects.phase != _effects.phase;
    const bool lightChanged = effects.multipleScattering != _effects.multipleScattering;
    _effects = effects;
    applyViewEffects();
    if (phaseChanged)
        _volumeDirty = true;
    if (lightChanged)
        _modelDirty = true;
}

void CloudNode::setMode(const CloudMode& mode)
{
    setLightModel(mode.lightModel);
    setRenderSettings(mode.renderSettings);
    setEffects(mode.effects);
}

void CloudNode::setHaze(double density, const osg::Vec3d& color, double scaleHeight)
{
    RenderSettings settings = _renderSettings;
    settings.hazeDensity = density;
    settings.hazeScaleHeight = scaleHeight;
    // Both or neither: the colour is checked (and kept) by the technique.
    if (!acceptedOrWarned(settings, LC, "haze") || !_technique->setHazeColor(color))
        return;
    if (settings.hazeDensity == _renderSettings.hazeDensity &&
        settings.hazeScaleHeight == _renderSettings.hazeScaleHeight)
        return;
    _renderSettings = settings;
    applyViewEffects();
}

const osg::Vec3d& CloudNode::getHazeColor() const
{
    return _technique->getHazeColor();
}

void CloudNode::setColors(const osg::Vec3d& sun, const osg::Vec3d& sky)
{
    _sunColor = sun;
    _skyColor = sky;
    // The technique validates; at night the sun part stays black.
    _technique->setColors(_night ? osg::Vec3d() : _sunColor, _skyColor);
}

bool CloudNode::isNight() const
{
    return _sunDirection.z() < std::sin(_nightElevationDeg * M_PI / 180.0);
}

double CloudNode::transmittance(const osg::Vec3d& a, const osg::Vec3d& b) const
{
    osg::ref_ptr<const CloudVolume> volume;
    {
        std::lock_guard<std::mutex> lock(_queryMutex);
        volume = _queryVolume;
    }
    return volume.valid() ? std::exp(-volume->opticalDepth(a, b)) : 1.0;
}

double CloudNode::extinctionAt(const osg::Vec3d& p) const
{
    osg::ref_ptr<const CloudVolume> volume;
    {
        std::lock_guard<std::mutex> lock(_queryMutex);
        volume = _queryVolume;
    }
    int i, j, k;
    if (!volume.valid() || !volume->cellAt(p, i, j, k))
        return 0.0;
    return double(volume->extinction(i, j, k));
}

osg::ref_ptr<osg::Shader> CloudNode::getShadowShader()
{
    return cloudsShadowShader();
}

void CloudNode::addShadowReceiver(osg::Node* receiver, unsigned int unit)
{
    if (!receiver)
        return;
    removeShadowReceiver(receiver);
    if (!_shadowTexture.valid())
    {
        // One white texel until the first table: no shadow.
        osg::ref_ptr<osg::Image> white = new osg::Image;
        white->allocateImage(1, 1, 1, GL_RED, GL_FLOAT);
        *reinterpret_cast<float*>(white->data()) = 1.0f;
        _shadowTexture = new osg::Texture2D(white.get());
        _shadowTexture->setInternalFormat(GL_R32F);
        _shadowTexture->setSourceFormat(GL_RED);
        _shadowTexture->setSourceType(GL_FLOAT);
        _shadowTexture->setFilter(osg::Texture::MIN_FILTER, osg::Texture::LINEAR);
        _shadowTexture->setFilter(osg::Texture::MAG_FILTER, osg::Texture::LINEAR);
        _shadowTexture->setWrap(osg::Texture::WRAP_S, osg::Texture::CLAMP_TO_EDGE);
        _shadowTexture->setWrap(osg::Texture::WRAP_T, osg::Texture::CLAMP_TO_EDGE);
        _shadowTexture->setResizeNonPowerOfTwoHint(false);
        _shadowArea = new osg::Uniform("u_cloudsShadowArea", osg::Vec4(0.0f, 0.0f, 1.0f, 1.0f));
        _shadowSun = new osg::Uniform("u_cloudsShadowSun", osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
        applyShadowMap(_shadowMap.get());
    }
    osg::StateSet* ss = receiver->getOrCreateStateSet();
    // The table and its uniforms change in the update traversal while a draw may still read them.
    ss->setDataVariance(osg::Object::DYNAMIC);
    ss->setTextureAttribute(unit, _shadowTexture.get());
    ss->addUniform(new osg::Uniform("u_cloudsShadowMap", int(unit)));
    ss->addUniform(_shadowArea.get());
    ss->addUniform(_shadowSun.get());
    _shadowReceivers.push_back(ShadowReceiver{receiver, unit});
}

void CloudNode::removeShadowReceiver(osg::Node* receiver)
{
    for (auto it = _shadowReceivers.begin(); it != _shadowReceivers.end();)
    {
        osg::ref_ptr<osg::Node> node;
        if (!it->node.lock(node) || node.get() == receiver)
        {
            if (node.valid() && node->getStateSet())
            {
                osg::StateSet* ss = node->getStateSet();
                ss->removeTextureAttribute(it->unit, osg::StateAttribute::TEXTURE);
                ss->removeUniform("u_cloudsShadowMap");
                ss->removeUniform("u_cloudsShadowArea");
                ss->removeUniform("u_cloudsShadowSun");
            }
            it = _shadowReceivers.erase(it);
        }
        else
            ++it;
    }
}

unsigned int CloudNode::getNumActiveShadowReceivers() const
{
    unsigned int n = 0;
    for (const ShadowReceiver& r : _shadowReceivers)
    {
        osg::ref_ptr<osg::Node> node;
        if (r.node.lock(node) && node->getNumParents() > 0)
            ++n;
    }
    return n;
}

void CloudNode::applyShadowMap(const CloudShadowMap* map)
{
    _shadowMap = map;
    if (!_shadowTexture.valid())
        return;
    if (!map || _night)
    {
        _shadowSun->set(osg::Vec4(0.0f, 0.0f, 0.0f, 0.0f));
        return;
    }
    osg::ref_ptr<osg::Image> image = new osg::Image;
    image->allocateImage(map->width, map->height, 1, GL_RED, GL_FLOAT);
    image->setPacking(1);
    std::copy(map->transmittance.begin(), map->transmittance.end(), reinterpret_cast<float*>(image->data()));
    _shadowTexture->setImage(image.get());
    _shadowArea->set(osg::Vec4(float(map->origin.x()), float(map->origin.y()),
                               float(1.0 / (map->texel.x() * map->width)),
                               float(1.0 / (map->texel.y() * map->height))));
    _shadowSun->set(osg::Vec4(float(map->sunDirection.x() / map->sunDirection.z()),
                              float(map->sunDirection.y() / map->sunDirection.z()), float(map->planeZ),
                              1.0f));
}

LightModel CloudNode::getEffectiveLightModel() const
{
    LightModel model = _lightModel;
    if (!_effects.multipleScattering)
    {
        model.mode = LightModel::SINGLE;
        model.photons = 0;
    }
    return model;
}

RenderSettings CloudNode::getEffectiveRenderSettings() const
{
    RenderSettings settings = _renderSettings;
    settings.jitter = settings.jitter && _effects.jitter;
    if (!_effects.ambientSky)
        settings.ambient = 0.0;
    return settings;
}

void CloudNode::applyViewEffects()
{
    // Uniforms and defines only; the viewer's DYNAMIC state set keeps this safe during a draw
    // when called from the update phase, as every scene-graph change should be.
    // Validated once, in setRenderSettings(): the effects only switch jitter or the ambient off.
    _technique->applyRenderSettings(getEffectiveRenderSettings());
    _technique->setInCloud(_effects.inCloud);
    _technique->setSceneDepth(_effects.sceneDepth);
}

namespace
{
// Cells of g after averaging blocks of f (coarsenVolume's sizes: a partial last block counts).
osg::Vec3i coarsenedCells(const VolumeGrid& g, const osg::Vec3i& f)
{
    return osg::Vec3i((g.nx + f.x() - 1) / f.x(), (g.ny + f.y() - 1) / f.y(), (g.nz + f.z() - 1) / f.z());
}
} // namespace

osg::Vec3i CloudNode::textureCoarsening(const VolumeGrid& g) const
{
    // Each side within the technique's limit, then all of them doubled until the images fit too.
    const int limit = std::max(1, _technique->getMaxTextureSize());
    osg::Vec3i f((g.nx + limit - 1) / limit, (g.ny + limit - 1) / limit, (g.nz + limit - 1) / limit);
    for (osg::Vec3i c = coarsenedCells(g, f); !_technique->fitsTextureLimits(c.x(), c.y(), c.z());
         c = coarsenedCells(g, f))
        f = osg::Vec3i(2 * f.x(), 2 * f.y(), 2 * f.z());
    return f;
}

void CloudNode::setMemoryBudget(std::uint64_t bytes)
{
    _memoryBudget = bytes;
    _volumeDirty = true;
}

std::uint64_t CloudNode::memoryNeeded(const CloudVolume& volume) const
{
    const VolumeGrid& g = volume.getGrid();
    const osg::Vec3i f = textureCoarsening(g);
    const int lobes = std::max(volume.getLobes().count, _effects.phase == CloudEffects::PHASE_VOLUME ? 0 : 2);
    const double full = double(g.voxelCount());
    const osg::Vec3i c = coarsenedCells(g, f);
    const double drawn = double(c.x()) * double(c.y()) * double(c.z());
    const double perCell = 8.0 + 4.0 * lobes; // extinction, albedo, lobe weights
    double bytes = 0.0;
    if (_effects.phase != CloudEffects::PHASE_VOLUME)
        bytes += full * perCell; // the phase-converted copy
    if (f.x() * f.y() * f.z() > 1)
        bytes += drawn * perCell; // the coarsened copy
    // Texture images: the medium (4 floats a cell), the lobe weights beyond two lobes.
    bytes += drawn * (16.0 + (lobes > 2 ? 16.0 : 0.0));
    // Light volumes: the engine's published and computing ones, the technique's drawn, fading
    // and uploading ones (one float a light cell each), and the relight's work space (two more).
    const double d = double(std::max(1, getEffectiveLightModel().downsample));
    bytes += drawn / (d * d * d) * 4.0 * 6.0;
    return bytes >= 1.8e19 ? std::numeric_limits<std::uint64_t>::max() : std::uint64_t(bytes);
}

std::string CloudNode::getError() const
{
    return _memoryError.empty() ? _technique->getError() : _memoryError;
}

osg::ref_ptr<const CloudVolume> CloudNode::fitTextureLimits(const CloudVolume* volume)
{
    _coarsening = osg::Vec3i(1, 1, 1);
    if (!volume || volume->getGrid().voxelCount() == 0)
        return volume;
    const VolumeGrid& g = volume->getGrid();
    const osg::Vec3i f = textureCoarsening(g);
    if (f == osg::Vec3i(1, 1, 1))
        return volume;
    std::string error;
    osg::ref_ptr<const CloudVolume> coarse = coarsenVolume(*volume, f.x(), f.y(), f.z(), error).get();
    if (!coarse)
    {
        OSG_WARN << LC << error << std::endl;
        return volume; // the technique refuses it and says why
    }
    _coarsening = f;
    OSG_NOTICE << LC << "the volume's " << g.nx << " x " << g.ny << " x " << g.nz
               << " cells exceed the 3-D texture limits (" << _technique->getMaxTextureSize()
               << " texels a side, 2 GiB an image): drawn and lit at " << coarse->getGrid().nx << " x "
               << coarse->getGrid().ny << " x " << coarse->getGrid().nz << ", every " << f.x() << " x "
               << f.y() << " x " << f.z() << " cells averaged" << std::endl;
    return coarse;
}

std::uint64_t CloudNode::getUploadedGeneration() const
{
    const LightVolume* drawn = _technique->getLight();
    return drawn ? drawn->getGeneration() : 0;
}

void CloudNode::update()
{
    // Night: nothing to light; the sky part only. Day again: relight for the sun as it is now.
    const bool night = isNight();
    if (night != _night)
    {
        _night = night;
        _technique->setColors(_night ? osg::Vec3d() : _sunColor, _skyColor);
        applyShadowMap(_shadowMap.get());
        if (!_night)
            _sunDirty = true;
    }
    // Shadows only while a receiver is in the scene (and the sun is up).
    const int shadowTexels = (!_night && getNumActiveShadowReceivers() > 0) ? 256 : 0;
    if (shadowTexels != _engine->getShadowMapTexels())
        _engine->setShadowMapTexels(shadowTexels); // turned on, it relights the sun with a table
    if (_modelDirty)
    {
        _engine->setModel(getEffectiveLightModel());
        _modelDirty = false;
    }
    // A context with a smaller 3-D texture limit than the volume was fitted to: fit it again.
    if (_volume.valid() && _technique->getMaxTextureSize() != _fittedTextureLimit)
        _volumeDirty = true;
    if (_volumeDirty)
    {
        // A volume the technique refuses (beyond the texture limits) is not lit either. Every
        // light newer than the generation the engine's setVolume returns is of the new volume
        // (or of the step it replaced in place, which fits the textures drawn). A volume beyond
        // the memory budget is refused before any copy, texture or light of it is made.
        _fittedTextureLimit = _technique->getMaxTextureSize();
        _memoryError.clear();
        if (_volume.valid())
        {
            const std::uint64_t budget = _memoryBudget > 0 ? _memoryBudget : defaultVolumeBudget();
            const std::uint64_t needed = memoryNeeded(*_volume);
            if (needed > budget)
            {
                const VolumeGrid& g = _volume->getGrid();
                _memoryError =
                    checkVolumeBudget("CloudNode: the volume, its textures and light", std::uint64_t(g.nx),
                                      std::uint64_t(g.ny), std::uint64_t(g.nz),
                                      double(needed) / double(std::max<std::size_t>(1, g.voxelCount())),
                                      budget) +
                    "; not drawn (CloudNode::setMemoryBudget)";
                OSG_WARN << LC << _memoryError << std::endl;
            }
        }
        _drawnVolume =
            _volume.valid() && _memoryError.empty() ? applyPhase(*_volume, _effects.phase) : nullptr;
        _drawnVolume = fitTextureLimits(_drawnVolume.get());
        _technique->setVolume(_drawnVolume.get());
        _generationAtVolume =
            _engine->setVolume(_technique->getError().empty() ? _drawnVolume.get() : nullptr);
        {
            std::lock_guard<std::mutex> lock(_queryMutex);
            _queryVolume = _technique->getError().empty() ? _drawnVolume : nullptr;
        }
        // Replaced in place (the same grid: weather moving on), the technique keeps the light
        // drawn until the new volume's replaces it; otherwise it has dropped it, and nothing is
        // drawn until then.
        _volumeDirty = false;
        _sunDirty = true;
    }
    // A software GL shares the cores with the lighting: the automatic budget paces relights.
    _engine->setSoftwareRenderer(_technique->drawsOnSoftwareRenderer());
    _engine->frame();
    if (_sunDirty && _volume.valid() && !_night)
    {
        _engine->requestSun(_sunDirection);
        _sunDirty = false;
    }
    // Night over a volume with no light of it yet (the night began first): one dark light, the
    // zeros computeLight gives a sun below the horizon without a sweep, so that its sky part is
    // drawn. Nothing else is lit at night.
    if (_night && _drawnVolume.valid() && _technique->getError().empty() &&
        _technique->getNewestLightGeneration() == 0 && _engine->getGeneration() <= _generationAtVolume)
        _engine->requestSun(osg::Vec3d(0.0, 0.0, -1.0));

    // One atomic load a frame; the light is taken only when the engine has published one newer
    // than the volume and than the technique's newest, and the technique is ready for it (not
    // still uploading or fading in the one before): the technique uploads it over the next
    // frames and draws it once it is whole, and the newest light is taken then. The engine
    // numbers the lights and the technique holds them: this node keeps no count of its own but
    // the engine's generation at the volume.
    const std::uint64_t generation = _engine->getGeneration();
    if (_volume.valid() && generation > _generationAtVolume && _technique->isReadyForLight() &&
        generation != _technique->getNewestLightGeneration())
    {
        osg::ref_ptr<const LightVolume> light = _engine->getLight();
        if (light.valid() && light->getGeneration() > _generationAtVolume)
        {
            _technique->setLight(light.get());
            // No light of the clouds drawn yet (none seen so far): nothing for the shadows to
            // agree with, so they need not wait for the first view of the clouds.
            if (!_technique->hasLight() && !_shadowReceivers.empty())
                applyShadowMap(light->getShadowMap());
        }
    }
    if (!_technique->checkProgram())
        return; // the clouds are off: nothing to light or upload
    if (_technique->advanceLight())
    {
        // The shadow table of the light now drawn: the same sun as the clouds' lighting.
        if (!_shadowReceivers.empty())
            applyShadowMap(_technique->getLight()->getShadowMap());
    }
}

void CloudNode::traverse(osg::NodeVisitor& nv)
{
    if (nv.getVisitorType() == osg::NodeVisitor::UPDATE_VISITOR)
    {
        update();
    }
    else if (osgUtil::CullVisitor* cv = nv.asCullVisitor())
    {
        _technique->cull(cv);
    }
    else if (dynamic_cast<osgUtil::GLObjectsVisitor*>(&nv))
    {
        // Only the compile visitor reaches the technique's subgraph. The proxy box is drawing
        // machinery, not scene content: intersection visitors (height above terrain, line of
        // sight, picking) must not hit a 400 km box, and the Optimizer must not rewrite geometry
        // the shader expects in its local frame. Release goes through releaseGLObjects().
        _technique->traverse(nv);
    }
    osg::Group::traverse(nv);
}

osg::BoundingSphere CloudNode::computeBound() const
{
    // The technique's box is not a child: without this the node would be culled away.
    osg::BoundingSphere bound = osg::Group::computeBound();
    if (_volume.valid() && _volume->getGrid().voxelCount() > 0)
    {
        const osg::BoundingBoxd box = _volume->getGrid().bounds();
        bound.expandBy(osg::BoundingSphere(osg::BoundingSphere::vec_type(box.center()),
                                           osg::BoundingSphere::value_type(box.radius())));
    }
    return bound;
}

void CloudNode::resizeGLObjectBuffers(unsigned int maxSize)
{
    osg::Group::resizeGLObjectBuffers(maxSize);
    _technique->resizeGLObjectBuffers(maxSize);
}

void CloudNode::releaseGLObjects(osg::State* state) const
{
    osg::Group::releaseGLObjects(state);
    _technique->releaseGLObjects(state);
}

} // namespace osgClouds
