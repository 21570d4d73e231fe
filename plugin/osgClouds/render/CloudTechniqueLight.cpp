/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// CloudTechnique's light: a new light volume handed over (setLight), uploaded slab by slab into
// the back texture of each context while the front one is drawn, swapped in once every context
// that draws has it, then faded in over the previous one (advanceLight, each update).
#include <osgClouds/CloudTechnique>
#include <osgClouds/LightVolume>

#include "render/LightBuffers.h"
#include "render/RenderPasses.h"

#include <osg/Notify>
#include <osgUtil/CullVisitor>

#include <algorithm>
#include <mutex>
#include <vector>

#define LC "[osgClouds::CloudTechnique] "

namespace osgClouds
{

using namespace render;

std::uint64_t CloudTechnique::getNewestLightGeneration() const
{
    const LightVolume* newest = _pendingLight.valid() ? _pendingLight.get() : _light.get();
    return newest ? newest->getGeneration() : 0;
}

void CloudTechnique::setLight(const LightVolume* light)
{
    if (!light || !_volume.valid() || !_transform->getNumChildren())
    {
        _light = nullptr;
        _pendingLight = nullptr;
        return;
    }
    const VolumeGrid& lg = light->getGrid();
    // Storage is allocated per light grid size: another size builds both buffers anew (and shows
    // the new light once it is uploaded, as always).
    // The scattered light likewise, on its own grid; a light without one, or of another size,
    // starts both anew.
    const bool scattered = light->hasScattered();
    const VolumeGrid& sg = light->getScattered().grid;
    const bool scatteredFits =
        scattered ? _scatteredBuffers.valid() && _scatteredBuffers->fits(sg, ScatteredLight::kBlocks)
                  : !_scatteredBuffers.valid();
    if (!_lightBuffers.valid() || !_lightBuffers->fits(lg) || !scatteredFits)
    {
        _lightBuffers = new LightBuffers(lg.nx, lg.ny, lg.nz);
        _scatteredBuffers =
            scattered ? new LightBuffers(sg.nx, sg.ny, sg.nz * ScatteredLight::kBlocks, 4) : nullptr;
        _scatteredZCentres = nullptr;
        _stateSet->removeTextureAttribute(UNIT_LIGHT, osg::StateAttribute::TEXTURE);
        _stateSet->removeTextureAttribute(UNIT_LIGHT_PREVIOUS, osg::StateAttribute::TEXTURE);
        for (int unit = UNIT_SCATTERED; unit <= UNIT_SCATTERED_Z; ++unit)
            _stateSet->removeTextureAttribute(unit, osg::StateAttribute::TEXTURE);
        _light = nullptr;
        _blendFrame = 0;
        updateDefines();
        ++_lightAllocations;
    }
    _pendingLight = light;
    _pendingHanded = false;
    // The back texture holds the previous light while it fades out: the new one goes in after.
    if (_blendFrame == 0)
    {
        handPendingLight();
    }
}

void CloudTechnique::handPendingLight()
{
    _lightBuffers->back()->setLight(_pendingLight.get(), _uploadSlabs);
    if (_scatteredBuffers.valid())
        _scatteredBuffers->back()->setLight(_pendingLight.get(), _uploadSlabs);
    _pendingHanded = true;
}

bool CloudTechnique::advanceLight()
{
    // A fade in progress moves on by a frame; when it ends, the back texture is free again.
    if (_blendFrame > 0)
    {
        if (++_blendFrame > _blendFrames)
        {
            _blendFrame = 0;
            _stateSet->removeTextureAttribute(UNIT_LIGHT_PREVIOUS, osg::StateAttribute::TEXTURE);
            updateDefines();
        }
        else
            _lightBlend->set(float(_blendFrame) / float(_blendFrames + 1));
    }
    if (_pendingLight.valid() && !_pendingHanded && _blendFrame == 0)
        handPendingLight();
    if (!_pendingLight.valid() || !_pendingHanded || !_lightBuffers->back()->complete() ||
        (_scatteredBuffers.valid() && !_scatteredBuffers->back()->complete()))
        return false;
    // Every context that draws has the whole new light: it becomes the one drawn, with its
    // uniforms, in this update traversal (no frame sees half of one light and half of another).
    // With a light drawn before it of the same grid, the old one fades out over _blendFrames.
    const bool fade = _light.valid() && _blendFrames > 0;
    if (fade)
    {
        // A light's sun is a unit vector (LightVolume).
        _stateSet->addUniform(
            new osg::Uniform("u_sunDirectionPrevious", osg::Vec3(_light->getSunDirection())));
    }
    _lightBuffers->swap();
    _stateSet->setTextureAttribute(UNIT_LIGHT, _lightBuffers->frontTexture());
    if (_scatteredBuffers.valid())
    {
        _scatteredBuffers->swap();
        _stateSet->setTextureAttribute(UNIT_SCATTERED, _scatteredBuffers->frontTexture());
    }
    if (fade)
    {
        _blendFrame = 1;
        _lightBlend->set(1.0f / float(_blendFrames + 1));
        _stateSet->setTextureAttribute(UNIT_LIGHT_PREVIOUS, _lightBuffers->backTexture());
        updateDefines();
    }
    else if (_blendFrames > 0)
    {
        // The first light: one frame "fades" from itself (weight 1, the image exactly the light's),
        // so the fading program is compiled now, beside the first frame's own compile, and not in
        // the middle of a flight when the sun first moves (on llvmpipe 100+ ms, one frame 2.6x
        // the others' in the bench's sun run).
        _blendFrame = _blendFrames;
        _lightBlend->set(1.0f);
        _stateSet->addUniform(
            new osg::Uniform("u_sunDirectionPrevious", osg::Vec3(_pendingLight->getSunDirection())));
        _stateSet->setTextureAttribute(UNIT_LIGHT_PREVIOUS, _lightBuffers->frontTexture());
        updateDefines();
    }
    const LightVolume* light = _pendingLight.get();
    const VolumeGrid& g = _volume->getGrid();
    const VolumeGrid& lg = light->getGrid();
    _stateSet->addUniform(new osg::Uniform("u_sunDirection", osg::Vec3(light->getSunDirection())));
    _stateSet->addUniform(new osg::Uniform("u_lightOrigin", osg::Vec3(gridMinCorner(lg) - gridMinCorner(g))));
    _stateSet->addUniform(new osg::Uniform("u_lightCells", cells(lg)));
    _stateSet->addUniform(new osg::Uniform("u_lightInvSpacing", invSpacing(lg)));
    const bool scattered = _scatteredBuffers.valid();
    const VolumeGrid& sg = light->getScattered().grid;
    if (scattered)
    {
        _stateSet->addUniform(
            new osg::Uniform("u_scatteredOrigin", osg::Vec3(gridMinCorner(sg) - gridMinCorner(g))));
        _stateSet->addUniform(new osg::Uniform("u_scatteredCells", cells(sg)));
        _stateSet->addUniform(new osg::Uniform("u_scatteredInvSpacing", invSpacing(sg)));
    }
    if (scattered != _scattered)
    {
        _scattered = scattered;
        updateDefines();
    }

    // CLOUDS_NONUNIFORM_Z applies to both grids once either is non-uniform.
    const bool nonUniform = !g.isUniformZ() || !lg.isUniformZ() || (scattered && !sg.isUniformZ());
    if (nonUniform)
    {
        if (!_densityZCentres.valid())
        {
            _densityZCentres = makeLevelCentres(g, gridMinCorner(g).z());
            _stateSet->setTextureAttribute(UNIT_DENSITY_Z, _densityZCentres.get());
        }
        const bool sameLevels = _light.valid() && _light->getGrid().zLevels == lg.zLevels &&
                                _light->getGrid().origin.z() == lg.origin.z();
        if (!_lightZCentres.valid() || !sameLevels)
        {
            _lightZCentres = makeLevelCentres(lg, gridMinCorner(g).z());
            _stateSet->setTextureAttribute(UNIT_LIGHT_Z, _lightZCentres.get());
        }
        if (scattered && !_scatteredZCentres.valid())
        {
            // Made with the buffers (a new scattered grid makes new buffers).
            _scatteredZCentres = makeLevelCentres(sg, gridMinCorner(g).z());
            _stateSet->setTextureAttribute(UNIT_SCATTERED_Z, _scatteredZCentres.get());
        }
    }
    if (nonUniform != _nonUniformZ)
    {
        _nonUniformZ = nonUniform;
        updateDefines();
    }
    _light = _pendingLight;
    _pendingLight = nullptr;
    return true;
}

void CloudTechnique::setLightBlendFrames(int frames)
{
    _blendFrames = std::max(0, frames);
}

void CloudTechnique::setLightUploadSlabs(int slabs)
{
    _uploadSlabs = std::max(1, slabs);
}

osg::Drawable* CloudTechnique::viewUploader(osgUtil::CullVisitor* cv)
{
    std::lock_guard<std::mutex> lock(_viewMutex);
    ViewState& view = _views[cv];
    if (view.uploaderBuffers != _lightBuffers || view.uploaderScattered != _scatteredBuffers)
    {
        view.lightUploader = new LightUploader(_lightBuffers.get(), _scatteredBuffers.get());
        view.uploaderBuffers = _lightBuffers;
        view.uploaderScattered = _scatteredBuffers;
    }
    return view.lightUploader.get();
}

} // namespace osgClouds
