/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudNode>

#include <osg/Notify>
#include <osgUtil/CullVisitor>
#include <osgUtil/GLObjectsVisitor>

#include <cmath>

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
      _volumeDirty(rhs._volume.valid()), _modelDirty(false), _sunDirty(true)
{
    // A worker thread and GL objects are never shared: the copy lights and draws on its own,
    // starting from the same volume, model and sun.
    _engine = new LightingEngine(getEffectiveLightModel());
    _technique = new CloudTechnique;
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
    const std::string error = model.validate();
    if (!error.empty())
    {
        OSG_WARN << LC << "light model refused, keeping the previous one: " << error << std::endl;
        return;
    }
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
    if (direction == _sunDirection)
        return;
    _sunDirection = direction;
    _sunDirty = true;
}

void CloudNode::setRenderSettings(const ReferenceRenderSettings& settings)
{
    const std::string error = settings.validate();
    if (!error.empty())
    {
        OSG_WARN << LC << "render settings refused, keeping the previous ones: " << error << std::endl;
        return;
    }
    _renderSettings = settings;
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

LightModel CloudNode::getEffectiveLightModel() const
{
    LightModel model = _lightModel;
    if (!_effects.multipleScattering)
        model.mode = LightModel::SINGLE;
    return model;
}

ReferenceRenderSettings CloudNode::getEffectiveRenderSettings() const
{
    ReferenceRenderSettings settings = _renderSettings;
    settings.jitter = settings.jitter && _effects.jitter;
    if (!_effects.ambientSky)
        settings.ambient = 0.0;
    return settings;
}

void CloudNode::applyViewEffects()
{
    // Uniforms and defines only; the viewer's DYNAMIC state set keeps this safe during a draw
    // when called from the update phase, as every scene-graph change should be.
    _technique->setRenderSettings(getEffectiveRenderSettings());
    _technique->setInCloud(_effects.inCloud);
    _technique->setSceneDepth(_effects.sceneDepth);
}

void CloudNode::update()
{
    if (_modelDirty)
    {
        _engine->setModel(getEffectiveLightModel());
        _modelDirty = false;
    }
    if (_volumeDirty)
    {
        // A volume the technique refuses (beyond the texture limits) is not lit either. The
        // engine publishes only lights of its current volume, so anything newer than this
        // generation belongs to the new volume.
        _drawnVolume = _volume.valid() ? applyPhase(*_volume, _effects.phase) : nullptr;
        _technique->setVolume(_drawnVolume.get());
        _engine->setVolume(_technique->getError().empty() ? _drawnVolume.get() : nullptr);
        _generationAtVolume = _engine->getGeneration();
        // Replaced in place (the same grid: weather moving on), the light drawn stays until the
        // new volume's replaces it; otherwise nothing is drawn until then.
        if (!_technique->isReplacedInPlace())
        {
            _uploadedGeneration = 0;
            _queuedGeneration = 0;
        }
        _volumeDirty = false;
        _sunDirty = true;
    }
    _engine->frame();
    if (_sunDirty && _volume.valid())
    {
        _engine->requestSun(_sunDirection);
        _sunDirty = false;
    }

    // One atomic load a frame; the light is taken only when a new one is published and the
    // technique is not still uploading (or fading in) the one before: the technique uploads it
    // over the next frames and draws it once it is whole, and the newest light is taken then.
    // (Replacing an upload in progress would starve the display while relights come faster
    // than an upload takes.)
    const std::uint64_t generation = _engine->getGeneration();
    if (_volume.valid() && generation > _generationAtVolume && generation != _queuedGeneration &&
        !_technique->getPendingLight() && !_technique->isBlendingLight())
    {
        osg::ref_ptr<const LightVolume> light = _engine->getLight();
        if (light.valid() && light->generation > _generationAtVolume)
        {
            _technique->setLight(light.get());
            _queuedGeneration = light->generation;
        }
    }
    if (_technique->advanceLight())
        _uploadedGeneration = _technique->getLight()->generation;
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
