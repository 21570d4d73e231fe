/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudDetail>
#include <osgClouds/CloudTechnique>
#include <osgClouds/Optics>
#include <osgClouds/Shaders>

#include "common/Refuse.h"
#include "render/LightBuffers.h"
#include "render/ProgramCheck.h"
#include "render/RenderPasses.h"

#include <osg/BlendFunc>
#include <osg/CullFace>
#include <osg/Depth>
#include <osg/GLExtensions>
#include <osg/Geode>
#include <osg/Geometry>
#include <osg/Notify>
#include <osg/Program>
#include <osg/Texture2D>
#include <osgUtil/CullVisitor>

#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdint>
#include <cstring>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#define LC "[osgClouds::CloudTechnique] "

#ifndef GL_DEPTH_CLAMP
#define GL_DEPTH_CLAMP 0x864F
#endif

namespace osgClouds
{

using namespace render;

CloudTechnique::CloudTechnique()
{
    _transform = new osg::MatrixTransform;
    _contextLimits = new ContextLimits;
    _limitProbe = new LimitProbe(_contextLimits.get());
    buildStateSet();
}

CloudTechnique::CloudTechnique(const CloudTechnique& rhs, const osg::CopyOp& copyop)
    : osg::Object(rhs, copyop), _settings(rhs._settings), _sceneDepth(rhs._sceneDepth), _inside(rhs._inside)
{
    // GL objects are never shared between techniques: the copy builds its own from the same
    // (immutable) volume and light.
    _transform = new osg::MatrixTransform;
    _contextLimits = new ContextLimits;
    _limitProbe = new LimitProbe(_contextLimits.get());
    buildStateSet();
    setVolume(rhs._volume.get());
    if (rhs._light.valid())
        setLight(rhs._light.get());
}

CloudTechnique::~CloudTechnique() {}

bool CloudTechnique::checkProgram()
{
    std::string log;
    {
        std::lock_guard<std::mutex> lock(_programStatus->mutex);
        if (!_programStatus->failed || _programFailed)
            return !_programFailed;
        log = _programStatus->log;
    }
    // The clouds are switched off; the rest of the scene goes on rendering.
    _programFailed = true;
    _error =
        "the cloud shader (clouds_raycast.vert/.frag, embedded or overridden on OSG_FILE_PATH) failed to "
        "compile or link; the clouds are off. " +
        (log.empty() ? std::string("OSG gave no log.") : "Its log:\n" + log);
    _programError = _error;
    OSG_WARN << LC << _error << std::endl;
    _transform->setNodeMask(0u);
    return false;
}

void CloudTechnique::buildStateSet()
{
    _programStatus = new ProgramStatus;
    _stateSet = new osg::StateSet;
    // Uniforms and the light texture change in the update traversal while a draw thread may
    // still read the previous frame: DYNAMIC makes the viewer wait for the draw.
    _stateSet->setDataVariance(osg::Object::DYNAMIC);

    _program = new osg::Program;
    _program->setName("osgClouds::clouds_raycast");
    _program->addShader(new osg::Shader(osg::Shader::VERTEX, shaderSource("clouds_raycast.vert")));
    _program->addShader(new osg::Shader(osg::Shader::FRAGMENT, shaderSource("clouds_raycast.frag")));
    _stateSet->setAttributeAndModes(_program.get(), osg::StateAttribute::ON);

    // The back faces select the pixels; the shader clips the ray to the box itself. Depth clamp
    // keeps far faces beyond the far plane. The clouds never write depth; how they meet opaque
    // depth is setSceneDepth()'s.
    _stateSet->setAttributeAndModes(new osg::CullFace(osg::CullFace::FRONT), osg::StateAttribute::ON);
    _stateSet->setMode(GL_DEPTH_CLAMP, osg::StateAttribute::ON);
    _depth = new osg::Depth(osg::Depth::LEQUAL, 0.0, 1.0, false);
    _stateSet->setAttribute(_depth.get());
    _stateSet->setAttributeAndModes(new osg::BlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA),
                                    osg::StateAttribute::ON);
    _stateSet->setMode(GL_LIGHTING, osg::StateAttribute::OFF | osg::StateAttribute::PROTECTED);
    _stateSet->setRenderBinDetails(10, "DepthSortedBin");

    _stateSet->addUniform(new osg::Uniform("u_medium", int(UNIT_MEDIUM)));
    _stateSet->addUniform(new osg::Uniform("u_lobeWeights", int(UNIT_LOBE_WEIGHTS)));
    _stateSet->addUniform(new osg::Uniform("u_light", int(UNIT_LIGHT)));
    _stateSet->addUniform(new osg::Uniform("u_densityZCentres", int(UNIT_DENSITY_Z)));
    _stateSet->addUniform(new osg::Uniform("u_lightZCentres", int(UNIT_LIGHT_Z)));
    _stateSet->addUniform(new osg::Uniform("u_skipMaxExtinction", int(UNIT_SKIP_MAX)));
    _stateSet->addUniform(new osg::Uniform("u_skipZBounds", int(UNIT_SKIP_Z)));
    _stateSet->addUniform(new osg::Uniform("u_sceneDepth", int(UNIT_SCENE_DEPTH)));
    _stateSet->addUniform(new osg::Uniform("u_lightPrevious", int(UNIT_LIGHT_PREVIOUS)));
    _stateSet->addUniform(new osg::Uniform("u_scattered", int(UNIT_SCATTERED)));
    _stateSet->addUniform(new osg::Uniform("u_scatteredZCentres", int(UNIT_SCATTERED_Z)));
    _lightBlend = new osg::Uniform("u_lightBlend", 1.0f);
    _stateSet->addUniform(_lightBlend.get());
    _steps = new osg::Uniform("u_steps", _settings.steps);
    _stepCells = new osg::Uniform("u_stepCells", float(_settings.stepCells));
    _ambient = new osg::Uniform("u_ambient", float(_settings.ambient));
    _jitterSeed = new osg::Uniform("u_jitterSeed", static_cast<unsigned int>(_settings.jitterSeed));
    _earlyExit = new osg::Uniform("u_earlyExitTransmittance", float(_settings.earlyExitTransmittance));
    _boxMin = new osg::Uniform("u_boxMin", osg::Vec3());
    _boxMax = new osg::Uniform("u_boxMax", osg::Vec3());
    _msOctaves = new osg::Uniform("u_msOctaves", _settings.msOctaves);
    _msParams =
        new osg::Uniform("u_msParams", osg::Vec3(float(_settings.msEnergy), float(_settings.msExtinction),
                                                 float(_settings.msAnisotropy)));
    _stateSet->addUniform(_msOctaves.get());
    _stateSet->addUniform(_msParams.get());
    _scatteredEvery = new osg::Uniform("u_scatteredEvery", _settings.scatteredEvery);
    _stateSet->addUniform(_scatteredEvery.get());
    _sunColor = new osg::Uniform("u_sunColor", osg::Vec3(_sunColorValue));
    _skyColor = new osg::Uniform("u_skyColor", osg::Vec3(_skyColorValue));
    _hazeDensity = new osg::Uniform("u_hazeDensity", 0.0f);
    _hazeInvScaleHeight = new osg::Uniform("u_hazeInvScaleHeight", 0.0f);
    _hazeColor = new osg::Uniform("u_hazeColor", osg::Vec3(_hazeColorValue));
    _stateSet->addUniform(new osg::Uniform("u_detailNoise", int(UNIT_DETAIL)));
    _detailInvScale = new osg::Uniform("u_detailInvScale", 0.0f);
    _detailStrength = new osg::Uniform("u_detailStrength", 0.0f);
    _detailInvCore = new osg::Uniform("u_detailInvCore", 0.0f);
    _detailFeature = new osg::Uniform("u_detailFeature", 1.0f);
    for (osg::Uniform* u :
         {_steps.get(), _stepCells.get(), _ambient.get(), _jitterSeed.get(), _earlyExit.get(), _boxMin.get(),
          _boxMax.get(), _sunColor.get(), _skyColor.get(), _hazeDensity.get(), _hazeInvScaleHeight.get(),
          _hazeColor.get(), _detailInvScale.get(), _detailStrength.get(), _detailInvCore.get(),
          _detailFeature.get()})
        _stateSet->addUniform(u);
    setSceneDepth(_sceneDepth);
    setRenderSettings(_settings);
}

namespace
{
bool usableColor(const osg::Vec3d& c)
{
    for (int i = 0; i < 3; ++i)
        if (!std::isfinite(c[i]) || c[i] < 0.0 || c[i] > 1e3)
            return false;
    return true;
}
} // namespace

bool CloudTechnique::setHazeColor(const osg::Vec3d& color)
{
    if (!usableColor(color))
    {
        OSG_WARN << LC << "haze colour (" << color.x() << ", " << color.y() << ", " << color.z()
                 << ") is not finite and in [0, 1000]; keeping the previous one" << std::endl;
        return false;
    }
    _hazeColorValue = color;
    _hazeColor->set(osg::Vec3(color));
    return true;
}

void CloudTechnique::setColors(const osg::Vec3d& sun, const osg::Vec3d& sky)
{
    if (!usableColor(sun) || !usableColor(sky))
    {
        OSG_WARN << LC << "sun colour (" << sun.x() << ", " << sun.y() << ", " << sun.z()
                 << ") or sky colour (" << sky.x() << ", " << sky.y() << ", " << sky.z()
                 << ") is not finite and in [0, 1000]; keeping the previous ones" << std::endl;
        return;
    }
    if (sun == _sunColorValue && sky == _skyColorValue)
        return;
    _sunColorValue = sun;
    _skyColorValue = sky;
    _sunColor->set(osg::Vec3(sun));
    _skyColor->set(osg::Vec3(sky));
    updateDefines();
}

void CloudTechnique::setSceneDepth(bool on)
{
    _sceneDepth = on;
    // With the scene's depth the shader ends each ray at the opaque surface and the box needs no
    // depth test (its far faces may lie behind terrain that is inside the box); without it the
    // far faces are tested against the depth buffer (LEQUAL: depth clamp puts faces beyond the
    // far plane at 1), which is right only while nothing opaque is inside the box.
    _stateSet->setMode(GL_DEPTH_TEST, on ? osg::StateAttribute::OFF : osg::StateAttribute::ON);
    updateDefines();
}

void CloudTechnique::setRenderSettings(const RenderSettings& settings)
{
    if (acceptedOrWarned(settings, LC, "render settings"))
        applyRenderSettings(settings);
}

void CloudTechnique::applyRenderSettings(const RenderSettings& settings)
{
    const bool skipChanged =
        settings.skipEmpty != _settings.skipEmpty || settings.skipBlock != _settings.skipBlock;
    _settings = settings;
    _steps->set(_settings.steps);
    _stepCells->set(float(_settings.stepCells));
    _ambient->set(float(_settings.ambient));
    _jitterSeed->set(static_cast<unsigned int>(_settings.jitterSeed));
    _earlyExit->set(float(_settings.earlyExitTransmittance));
    _msOctaves->set(_settings.msOctaves);
    _scatteredEvery->set(_settings.scatteredEvery);
    _msParams->set(
        osg::Vec3(float(_settings.msEnergy), float(_settings.msExtinction), float(_settings.msAnisotropy)));
    if (skipChanged || !_settings.skipEmpty)
        updateEmptySpace();
    updateDerivedState();
}

void CloudTechnique::updateDerivedState()
{
    updateBounds();
    updateHaze();
    updateDetail();
    updateDefines();
}

void CloudTechnique::updateDetail()
{
    // 10. The noise is the same for every technique; each has its own texture of it.
    const bool on = _settings.detailStrength > 0.0 && _volume.valid();
    if (on && !_detailNoise.valid())
    {
        const int n = DetailNoise::kSize;
        osg::ref_ptr<osg::Image> image = makeFloatImage(n, n, n, GL_RED);
        const std::vector<float>& values = DetailNoise::instance().values();
        std::memcpy(image->data(), values.data(), values.size() * sizeof(float));
        _detailNoise = makeTexture3D(image.get(), GL_R32F);
        for (osg::Texture::WrapParameter w :
             {osg::Texture::WRAP_S, osg::Texture::WRAP_T, osg::Texture::WRAP_R})
            _detailNoise->setWrap(w, osg::Texture::REPEAT);
    }
    if (on)
        _stateSet->setTextureAttribute(UNIT_DETAIL, _detailNoise.get());
    else
        _stateSet->removeTextureAttribute(UNIT_DETAIL, osg::StateAttribute::TEXTURE);
    _detailInvScale->set(float(1.0 / _settings.detailScale));
    _detailStrength->set(float(_settings.detailStrength));
    _detailInvCore->set(float(detailInverseCore(_volume.valid() ? _volume->getMaxExtinction() : 0.0)));
    _detailFeature->set(float(_settings.detailFeatureSize()));
}

void CloudTechnique::updateHaze()
{
    // 9. The shader's heights are local (world minus the grid's lowest corner): the density at its
    // z = 0 is the world's at that corner's height, computed here in double.
    _hazeDensity->set(
        float(_settings.hazeDensityAt(_volume.valid() ? gridMinCorner(_volume->getGrid()).z() : 0.0)));
    _hazeInvScaleHeight->set(float(_settings.hazeInvScaleHeight()));
}

void CloudTechnique::updateBounds()
{
    // 1. The box the rays are clipped to: the grid's, or the occupied one.
    const bool tight = _settings.tightBounds && _occupied.valid();
    _boxMin->set(tight ? osg::Vec3(_occupied._min) : osg::Vec3());
    _boxMax->set(tight ? osg::Vec3(_occupied._max) : osg::Vec3(_boxSize));
}

void CloudTechnique::updateEmptySpace()
{
    _stateSet->removeTextureAttribute(UNIT_SKIP_MAX, osg::StateAttribute::TEXTURE);
    _stateSet->removeTextureAttribute(UNIT_SKIP_Z, osg::StateAttribute::TEXTURE);
    _skipMax = nullptr;
    _skipZ = nullptr;
    _emptySpace = EmptySpaceGrid();
    if (!_settings.skipEmpty || !_volume.valid())
        return;
    _emptySpace = EmptySpaceGrid::build(*_volume, _settings.skipBlock);
    const EmptySpaceGrid& e = _emptySpace;
    osg::ref_ptr<osg::Image> image = makeFloatImage(e.nx, e.ny, e.nz, GL_RED);
    std::memcpy(image->data(), e.maxExtinction.data(), e.maxExtinction.size() * sizeof(float));
    _skipMax = makeTexture3D(image.get(), GL_R32F);
    // Read with texelFetch: NEAREST, so that no filter could ever blend a zero into a non-zero.
    _skipMax->setFilter(osg::Texture::MIN_FILTER, osg::Texture::NEAREST);
    _skipMax->setFilter(osg::Texture::MAG_FILTER, osg::Texture::NEAREST);
    _skipZ = makeTable(e.zBounds);
    _stateSet->setTextureAttribute(UNIT_SKIP_MAX, _skipMax.get());
    _stateSet->setTextureAttribute(UNIT_SKIP_Z, _skipZ.get());
    _stateSet->addUniform(new osg::Uniform("u_skipCells", osg::Vec3(float(e.nx), float(e.ny), float(e.nz))));
    // Macro levels of uniform levels are uniform (all but a shorter last one, whose top is the
    // box's: the z exit is then beyond the box, where the ray ends anyway).
    const float sizeZ = e.nz > 0 ? float(e.zBounds[1] - e.zBounds[0]) : 1.0f;
    _stateSet->addUniform(
        new osg::Uniform("u_skipCellSize", osg::Vec3(float(e.sizeX), float(e.sizeY), sizeZ)));
}

void CloudTechnique::updateDefines()
{
    // An effect that is off is not compiled in: each combination is its own program.
    auto define = [this](const char* name, bool on)
    {
        if (on)
            _stateSet->setDefine(name);
        else
            _stateSet->removeDefine(name);
    };
    define("CLOUDS_JITTER", _settings.jitter);
    define("CLOUDS_EARLY_EXIT", _settings.earlyExitTransmittance > 0.0);
    define("CLOUDS_HAZE", _settings.hazeDensity > 0.0);
    define("CLOUDS_DETAIL", _settings.detailStrength > 0.0 && _volume.valid());
    define("CLOUDS_NONUNIFORM_Z", _nonUniformZ);
    define("CLOUDS_SKIP_EMPTY", _skipMax.valid());
    define("CLOUDS_SKIP_ZERO_SAMPLES", _settings.skipZeroSamples);
    define("CLOUDS_SCENE_DEPTH", _sceneDepth);
    define("CLOUDS_SEPARATE_WEIGHTS", _separateWeights);
    define("CLOUDS_LIGHT_BLEND", _blendFrame > 0);
    define("CLOUDS_MS_OCTAVES", _settings.msOctaves > 0);
    define("CLOUDS_SCATTERED", _scattered);
    define("CLOUDS_TINT",
           _sunColorValue != osg::Vec3d(1.0, 1.0, 1.0) || _skyColorValue != osg::Vec3d(1.0, 1.0, 1.0));
    // The drawn volume's lobe kinds as a constant (unused lobes isotropic): each lobe's phase
    // function is compiled alone instead of every kind's at every step.
    if (_volume.valid())
    {
        const PhaseLobes& lobes = _volume->getLobes();
        std::string kinds = "ivec4(";
        for (int l = 0; l < 4; ++l)
            kinds += std::to_string(l < lobes.count ? lobes.kind[l] : int(optics::CLOUDS_PHASE_ISOTROPIC)) +
                     (l < 3 ? "," : ")");
        _stateSet->setDefine("CLOUDS_LOBE_KINDS", kinds);
    }
    else
        _stateSet->removeDefine("CLOUDS_LOBE_KINDS");
}

void CloudTechnique::buildMedium()
{
    const VolumeGrid& g = _volume->getGrid();
    const std::size_t n = g.voxelCount();
    // Up to two lobes ride in the medium texture's B and A, so a step fetches the density grid
    // once; 3 or 4 lobes get their own texture (CLOUDS_SEPARATE_WEIGHTS), RG for the medium.
    const PhaseLobes& lobes = _volume->getLobes();
    const std::vector<float>& w = _volume->getPhaseWeights();
    const int count = lobes.count;
    _separateWeights = count > 2;
    osg::ref_ptr<osg::Image> medium = makeFloatImage(g.nx, g.ny, g.nz, _separateWeights ? GL_RG : GL_RGBA);
    float* m = reinterpret_cast<float*>(medium->data());
    const std::size_t stride = _separateWeights ? 2 : 4;
    for (std::size_t c = 0; c < n; ++c)
    {
        float* texel = m + stride * c;
        texel[0] = _volume->getExtinction()[c];
        texel[1] = _volume->getAlbedo()[c];
        if (!_separateWeights)
        {
            texel[2] = count > 0 ? w[std::size_t(count) * c] : 0.0f;
            texel[3] = count > 1 ? w[std::size_t(count) * c + 1] : 0.0f;
        }
    }
    // Same layout as the texture's: new contents in the same texture object.
    if (_medium.valid())
        _medium->setImage(medium.get());
    else
        _medium = makeTexture3D(medium.get(), _separateWeights ? GL_RG32F : GL_RGBA32F_ARB);
    _stateSet->setTextureAttribute(UNIT_MEDIUM, _medium.get());
    if (_separateWeights)
    {
        osg::ref_ptr<osg::Image> weights = makeFloatImage(g.nx, g.ny, g.nz, count == 3 ? GL_RGB : GL_RGBA);
        std::memcpy(weights->data(), w.data(), n * std::size_t(count) * sizeof(float));
        if (_lobeWeights.valid())
            _lobeWeights->setImage(weights.get());
        else
            _lobeWeights = makeTexture3D(weights.get(), count == 3 ? GL_RGB32F_ARB : GL_RGBA32F_ARB);
        _stateSet->setTextureAttribute(UNIT_LOBE_WEIGHTS, _lobeWeights.get());
    }
}

bool CloudTechnique::replaceVolume(const CloudVolume* volume)
{
    // The same grid and lobes: only the medium's contents change. The textures are refilled, the
    // occupied box and the empty-space grid rebuilt, and the light drawn stays until the next.
    // The volume drawn now, set again (its textures still fit): nothing changes.
    if (!volume || !_volume.valid() || !_error.empty() || !_medium.valid())
        return false;
    if (volume == _volume.get())
        return fitsTextureLimits(volume->getGrid());
    if (!_volume->sameLayout(*volume))
        return false;
    _volume = volume;
    buildMedium();
    _occupied = occupiedBox(*_volume);
    updateEmptySpace();
    updateDerivedState();
    return true;
}

void CloudTechnique::setVolume(const CloudVolume* volume)
{
    _replacedInPlace = replaceVolume(volume);
    if (_replacedInPlace)
        return;
    _volume = volume;
    _light = nullptr;
    _pendingLight = nullptr;
    _lightBuffers = nullptr;
    _scatteredBuffers = nullptr;
    _scatteredZCentres = nullptr;
    _scattered = false;
    _medium = nullptr;
    _lobeWeights = nullptr;
    _densityZCentres = nullptr;
    _lightZCentres = nullptr;
    for (int unit = UNIT_MEDIUM; unit <= UNIT_SKIP_Z; ++unit)
        _stateSet->removeTextureAttribute(unit, osg::StateAttribute::TEXTURE);
    for (int unit = UNIT_SCATTERED; unit <= UNIT_SCATTERED_Z; ++unit)
        _stateSet->removeTextureAttribute(unit, osg::StateAttribute::TEXTURE);
    _skipMax = nullptr;
    _skipZ = nullptr;
    _emptySpace = EmptySpaceGrid();
    _transform->removeChildren(0, _transform->getNumChildren());
    _nonUniformZ = false;
    _separateWeights = false;
    _blendFrame = 0;
    _pendingHanded = false;
    _stateSet->removeTextureAttribute(UNIT_LIGHT_PREVIOUS, osg::StateAttribute::TEXTURE);
    _occupied = osg::BoundingBoxd();
    _boxSize = osg::Vec3d();
    _error = _programError; // a failed program stays failed
    if (!_volume.valid() || _volume->getGrid().voxelCount() == 0)
    {
        updateDefines();
        return;
    }

    const VolumeGrid& g = _volume->getGrid();
    if (!fitsTextureLimits(g))
    {
        _error = "the volume's " + std::to_string(g.nx) + " x " + std::to_string(g.ny) + " x " +
                 std::to_string(g.nz) + " cells exceed the 3-D texture limit of " +
                 std::to_string(getMaxTextureSize()) + " texels a side or 2 GiB an image; not drawn";
        OSG_WARN << "[osgClouds::CloudTechnique] " << _error << std::endl;
        _volume = nullptr;
        updateDefines();
        return;
    }

    buildMedium();
    const PhaseLobes& lobes = _volume->getLobes();
    _stateSet->addUniform(new osg::Uniform(
        "u_lobeMask", osg::Vec4(lobes.count > 0 ? 1.0f : 0.0f, lobes.count > 1 ? 1.0f : 0.0f,
                                lobes.count > 2 ? 1.0f : 0.0f, lobes.count > 3 ? 1.0f : 0.0f)));
    osg::ref_ptr<osg::Uniform> kind = new osg::Uniform(osg::Uniform::INT_VEC4, "u_lobeKind");
    kind->set(lobes.kind[0], lobes.kind[1], lobes.kind[2], lobes.kind[3]);
    _stateSet->addUniform(kind.get());
    _stateSet->addUniform(
        new osg::Uniform("u_lobeParam", osg::Vec4(float(lobes.param[0]), float(lobes.param[1]),
                                                  float(lobes.param[2]), float(lobes.param[3]))));
    const glm::dvec4 spread = lobeSpreadG(lobes.kind, lobes.param);
    _stateSet->addUniform(new osg::Uniform(
        "u_lobeSpreadG", osg::Vec4(float(spread[0]), float(spread[1]), float(spread[2]), float(spread[3]))));

    const osg::BoundingBoxd box = g.bounds();
    const osg::Vec3d size(box.xMax() - box.xMin(), box.yMax() - box.yMin(), box.zMax() - box.zMin());
    _boxSize = size;
    _occupied = occupiedBox(*_volume);
    _stateSet->addUniform(new osg::Uniform("u_densityCells", cells(g)));
    _stateSet->addUniform(new osg::Uniform("u_densityInvSpacing", invSpacing(g)));

    // The local frame: world minus the density origin, so that float in the shader only holds
    // distances within the scene.
    _transform->setMatrix(osg::Matrixd::translate(gridMinCorner(g)));
    osg::ref_ptr<osg::Geode> geode = new osg::Geode;
    osg::ref_ptr<osg::Geometry> proxy = makeBox(size);
    proxy->setDrawCallback(new ProgramCheck(_program.get(), _programStatus.get()));
    geode->addDrawable(proxy.get());
    geode->setStateSet(_stateSet.get());
    _transform->addChild(geode.get());

    if (!g.isUniformZ())
    {
        _nonUniformZ = true;
        _densityZCentres = makeLevelCentres(g, gridMinCorner(g).z());
        _stateSet->setTextureAttribute(UNIT_DENSITY_Z, _densityZCentres.get());
    }
    updateEmptySpace();
    updateDerivedState();
}

CloudTechnique::ViewSlot& CloudTechnique::viewSlot(osgUtil::CullVisitor* cv)
{
    std::lock_guard<std::mutex> lock(_viewMutex);
    ViewState& view = _views[cv];
    // Without a frame stamp the traversal number still changes every frame, so the pool of
    // per-view state sets is reused instead of growing by one every cull.
    const unsigned int frame =
        cv->getFrameStamp() ? cv->getFrameStamp()->getFrameNumber() : cv->getTraversalNumber();
    if (view.frame != frame)
    {
        view.frame = frame;
        view.used = 0;
    }
    if (view.used == view.slots.size())
    {
        ViewSlot slot;
        slot.stateSet = new osg::StateSet;
        slot.stateSet->setDataVariance(osg::Object::DYNAMIC);
        slot.eyeLocal = new osg::Uniform("u_eyeLocal", osg::Vec3());
        slot.viewport = new osg::Uniform("u_viewport", osg::Vec4());
        slot.pixelAngle = new osg::Uniform("u_pixelAngle", 0.0f);
        slot.stateSet->addUniform(slot.eyeLocal.get());
        slot.stateSet->addUniform(slot.viewport.get());
        slot.stateSet->addUniform(slot.pixelAngle.get());
        slot.depth = makeDepthTexture();
        slot.stateSet->setTextureAttribute(UNIT_SCENE_DEPTH, slot.depth.get());
        slot.depthCopy = new DepthCopy(slot.depth.get());
        view.slots.push_back(slot);
    }
    return view.slots[view.used++];
}

bool CloudTechnique::isSoftwareRenderer(const std::string& glRenderer)
{
    std::string r = glRenderer;
    std::transform(r.begin(), r.end(), r.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    for (const char* name : {"llvmpipe", "softpipe", "software rasterizer", "swiftshader",
                             "apple software renderer", "gdi generic", "microsoft basic render driver"})
        if (r.find(name) != std::string::npos)
            return true;
    return false;
}

void CloudTechnique::ContextLimits::note(unsigned int contextID, int limit, bool softwareRenderer)
{
    std::lock_guard<std::mutex> lock(_mutex);
    _limits[contextID] = limit;
    if (softwareRenderer)
        _software.store(true);
    if (limit > 0 && (_smallest.load() == 0 || limit < _smallest.load()))
        _smallest.store(limit);
}

bool CloudTechnique::ContextLimits::known(unsigned int contextID) const
{
    std::lock_guard<std::mutex> lock(_mutex);
    return _limits.count(contextID) > 0;
}

bool CloudTechnique::drawsOnSoftwareRenderer() const
{
    return _contextLimits->software();
}

int CloudTechnique::getContextTextureLimit() const
{
    return _contextLimits->smallest();
}

int CloudTechnique::getMaxTextureSize() const
{
    const int context = getContextTextureLimit();
    return context > 0 ? std::min(_maxTextureSize, context) : _maxTextureSize;
}

bool CloudTechnique::fitsTextureLimits(int nx, int ny, int nz) const
{
    // The largest image is the lobe weights at up to 4 floats a cell.
    const std::uint64_t bytes =
        std::uint64_t(nx) * std::uint64_t(ny) * std::uint64_t(nz) * 4u * sizeof(float);
    return std::max({nx, ny, nz}) <= getMaxTextureSize() && bytes < (std::uint64_t(1) << 31);
}

void CloudTechnique::cull(osgUtil::CullVisitor* cv)
{
    // Nothing is drawn before the first light: a cloud lit by zeros would show as a dark
    // silhouette of ambient light only, which is not the cloud.
    if (!cv || !_transform->getNumChildren())
        return;
    // Nothing of the clouds is applied in a context before its 3-D texture limit is known (the
    // probe reads it in that context's draw), nor while the volume exceeds it: the node fits the
    // volume to the new limit in its next update traversal.
    const unsigned int contextID = cv->getState() ? cv->getState()->getContextID() : 0u;
    if (!_contextLimits->known(contextID))
    {
        _limitProbe->accept(*cv);
        return;
    }
    if (_volume.valid() && !fitsTextureLimits(_volume->getGrid()))
        return;
    // A light on its way reaches this view's context through the uploader, drawn or not.
    if (_pendingLight.valid() && _lightBuffers.valid())
    {
        viewUploader(cv)->accept(*cv);
    }
    if (!_light.valid())
        return;
    // Tight bounds of a volume with no extinction anywhere: nothing to draw.
    if (_settings.tightBounds && !_occupied.valid())
        return;

    // The eye in the volume's local frame, in double: the inverse of the model-view matrix at
    // this node, less the grid origin. Float only ever holds the (small) local coordinates.
    osg::Matrixd inverse;
    if (!inverse.invert(osg::Matrixd(*cv->getModelViewMatrix())))
        return;
    const osg::Vec3d eyeLocal = inverse.getTrans() - gridMinCorner(_volume->getGrid());

    // Not wanted inside the box: nothing to draw there.
    if (!_inside && _transform->getNumChildren())
    {
        const osg::Vec3d size = osg::Vec3d(_boxSize);
        if (eyeLocal.x() >= 0.0 && eyeLocal.y() >= 0.0 && eyeLocal.z() >= 0.0 && eyeLocal.x() <= size.x() &&
            eyeLocal.y() <= size.y() && eyeLocal.z() <= size.z())
            return;
    }

    ViewSlot& view = viewSlot(cv);
    view.eyeLocal->set(osg::Vec3(eyeLocal));
    const osg::Viewport* viewport = cv->getViewport();
    if (viewport)
    {
        view.viewport->set(osg::Vec4(float(viewport->x()), float(viewport->y()), float(viewport->width()),
                                     float(viewport->height())));
        // 10. A perspective projection's rows: 2 tan(fovy / 2) / height = 2 / (P11 height); an
        // orthographic one (P33 = 1) has no angle, and the detail is not faded.
        const osg::RefMatrix* projection = cv->getProjectionMatrix();
        const double p11 = projection ? (*projection)(1, 1) : 0.0;
        const bool perspective = projection && (*projection)(3, 3) == 0.0;
        view.pixelAngle->set(perspective && p11 > 0.0 && viewport->height() > 0.0
                                 ? float(2.0 / (p11 * viewport->height()))
                                 : 0.0f);
    }
    if (_sceneDepth)
        view.depthCopy->accept(*cv);
    cv->pushStateSet(view.stateSet.get());
    _transform->accept(*cv);
    cv->popStateSet();
}

void CloudTechnique::traverse(osg::NodeVisitor& nv)
{
    _transform->accept(nv);
}

osg::BoundingSphere CloudTechnique::computeBound() const
{
    return _transform->getNumChildren() ? _transform->getBound() : osg::BoundingSphere();
}

void CloudTechnique::resizeGLObjectBuffers(unsigned int maxSize)
{
    _transform->resizeGLObjectBuffers(maxSize);
    if (_lightBuffers.valid())
        _lightBuffers->resizeGLObjectBuffers(maxSize);
    if (_scatteredBuffers.valid())
        _scatteredBuffers->resizeGLObjectBuffers(maxSize);
    // The detail noise too: it stays held (and its GL object alive) while the detail is off.
    for (osg::Texture* t :
         {static_cast<osg::Texture*>(_skipMax.get()), static_cast<osg::Texture*>(_skipZ.get()),
          static_cast<osg::Texture*>(_detailNoise.get())})
        if (t)
            t->resizeGLObjectBuffers(maxSize);
    std::lock_guard<std::mutex> lock(_viewMutex);
    for (auto& view : _views)
        for (auto& slot : view.second.slots)
        {
            slot.stateSet->resizeGLObjectBuffers(maxSize);
            slot.depthCopy->resizeGLObjectBuffers(maxSize);
        }
}

osg::Texture3D* CloudTechnique::getLightTexture()
{
    return _light.valid() && _lightBuffers.valid() ? _lightBuffers->frontTexture() : nullptr;
}

void CloudTechnique::releaseGLObjects(osg::State* state) const
{
    _transform->releaseGLObjects(state);
    if (_lightBuffers.valid())
        _lightBuffers->releaseGLObjects(state);
    if (_scatteredBuffers.valid())
        _scatteredBuffers->releaseGLObjects(state);
    if (_detailNoise.valid())
        _detailNoise->releaseGLObjects(state);
    _stateSet->releaseGLObjects(state);
    std::lock_guard<std::mutex> lock(_viewMutex);
    for (const auto& view : _views)
        for (const auto& slot : view.second.slots)
        {
            slot.stateSet->releaseGLObjects(state);
            slot.depthCopy->releaseGLObjects(state);
        }
}

} // namespace osgClouds
