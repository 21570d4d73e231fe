/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudTechnique>
#include <osgClouds/Shaders>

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

namespace
{
enum TextureUnit
{
    UNIT_MEDIUM = 0,
    UNIT_LOBE_WEIGHTS = 1,
    UNIT_LIGHT = 2,
    UNIT_DENSITY_Z = 3,
    UNIT_LIGHT_Z = 4,
    UNIT_SKIP_MAX = 5,
    UNIT_SKIP_Z = 6,
    UNIT_SCENE_DEPTH = 7,
    // Not read by the shader: where the next light's texture is applied while it uploads.
    UNIT_LIGHT_UPLOAD = 8,
    // The previous light while CLOUDS_LIGHT_BLEND fades it out.
    UNIT_LIGHT_PREVIOUS = 9,
    // CLOUDS_SCATTERED: the scattered light, its level centres.
    UNIT_SCATTERED = 10,
    UNIT_SCATTERED_Z = 12
};

// The render bin of the depth copy: after the opaque bins, before the clouds' transparent bin 10.
const int kDepthCopyBin = 9;

// GL_LINEAR without mipmaps, CLAMP_TO_EDGE on every axis, float source data, no power-of-two
// resize (the shader's coordinates (f + 0.5) / n assume the texel count is the cell count).
void configureTexture3D(osg::Texture3D& texture, GLint internalFormat, GLenum sourceFormat)
{
    texture.setInternalFormat(internalFormat);
    texture.setSourceFormat(sourceFormat);
    texture.setSourceType(GL_FLOAT);
    texture.setFilter(osg::Texture::MIN_FILTER, osg::Texture::LINEAR);
    texture.setFilter(osg::Texture::MAG_FILTER, osg::Texture::LINEAR);
    texture.setWrap(osg::Texture::WRAP_S, osg::Texture::CLAMP_TO_EDGE);
    texture.setWrap(osg::Texture::WRAP_T, osg::Texture::CLAMP_TO_EDGE);
    texture.setWrap(osg::Texture::WRAP_R, osg::Texture::CLAMP_TO_EDGE);
    texture.setResizeNonPowerOfTwoHint(false);
    texture.setUseHardwareMipMapGeneration(false);
}

osg::ref_ptr<osg::Texture3D> makeTexture3D(osg::Image* image, GLint internalFormat)
{
    osg::ref_ptr<osg::Texture3D> texture = new osg::Texture3D(image);
    configureTexture3D(*texture, internalFormat, image->getPixelFormat());
    texture->setUnRefImageDataAfterApply(false);
    return texture;
}

osg::ref_ptr<osg::Image> makeFloatImage(int s, int t, int r, GLenum pixelFormat)
{
    osg::ref_ptr<osg::Image> image = new osg::Image;
    image->allocateImage(s, t, r, pixelFormat, GL_FLOAT);
    image->setPacking(1);
    return image;
}

// A 1-D R32F texture of values, read with texelFetch only, so the filter never applies; NEAREST
// keeps the texture complete.
osg::ref_ptr<osg::Texture1D> makeTable(const std::vector<double>& values)
{
    osg::ref_ptr<osg::Image> image = makeFloatImage(int(values.size()), 1, 1, GL_RED);
    float* data = reinterpret_cast<float*>(image->data());
    for (std::size_t k = 0; k < values.size(); ++k)
        data[k] = float(values[k]);
    osg::ref_ptr<osg::Texture1D> texture = new osg::Texture1D(image.get());
    texture->setInternalFormat(GL_R32F);
    texture->setSourceFormat(GL_RED);
    texture->setSourceType(GL_FLOAT);
    texture->setFilter(osg::Texture::MIN_FILTER, osg::Texture::NEAREST);
    texture->setFilter(osg::Texture::MAG_FILTER, osg::Texture::NEAREST);
    texture->setWrap(osg::Texture::WRAP_S, osg::Texture::CLAMP_TO_EDGE);
    texture->setResizeNonPowerOfTwoHint(false);
    texture->setUnRefImageDataAfterApply(false);
    return texture;
}

// The level centres of grid g in the volume's local frame (metres above originZ, the density
// grid's lowest corner).
osg::ref_ptr<osg::Texture1D> makeLevelCentres(const VolumeGrid& g, double originZ)
{
    std::vector<double> centres(std::size_t(g.nz));
    for (int k = 0; k < g.nz; ++k)
        centres[std::size_t(k)] = g.origin.z() - originZ + 0.5 * (g.zLevels[k] + g.zLevels[k + 1]);
    return makeTable(centres);
}

// The opaque scene's depth of one view, copied from the framebuffer before the clouds draw.
osg::ref_ptr<osg::Texture2D> makeDepthTexture()
{
    osg::ref_ptr<osg::Texture2D> texture = new osg::Texture2D;
    texture->setInternalFormat(GL_DEPTH_COMPONENT24);
    texture->setSourceFormat(GL_DEPTH_COMPONENT);
    texture->setSourceType(GL_UNSIGNED_INT);
    texture->setFilter(osg::Texture::MIN_FILTER, osg::Texture::NEAREST);
    texture->setFilter(osg::Texture::MAG_FILTER, osg::Texture::NEAREST);
    texture->setWrap(osg::Texture::WRAP_S, osg::Texture::CLAMP_TO_EDGE);
    texture->setWrap(osg::Texture::WRAP_T, osg::Texture::CLAMP_TO_EDGE);
    texture->setResizeNonPowerOfTwoHint(false);
    texture->setShadowComparison(false);
    return texture;
}

// A drawable that does GL work of its own in kDepthCopyBin (after the opaque bins, before the
// clouds): no bound, so it is neither culled nor counted in the near/far planes.
class PassDrawable : public osg::Drawable
{
public:
    explicit PassDrawable(const std::string& name)
    {
        setName(name);
        setUseDisplayList(false);
        setSupportsDisplayList(false);
        setCullingActive(false);
        osg::ref_ptr<osg::StateSet> stateSet = new osg::StateSet;
        stateSet->setRenderBinDetails(kDepthCopyBin, "RenderBin");
        setStateSet(stateSet.get());
    }
    PassDrawable(const PassDrawable& rhs, const osg::CopyOp& copyop) : osg::Drawable(rhs, copyop) {}
    PassDrawable() {}

    virtual osg::BoundingBox computeBoundingBox() const { return osg::BoundingBox(); }
};

// Copies the current viewport's depth buffer into a view's depth texture (glCopyTexSubImage2D
// once the size is known, reusing the texture object): it sees every opaque object of the view
// and none of the clouds.
class DepthCopy : public PassDrawable
{
public:
    explicit DepthCopy(osg::Texture2D* texture) : PassDrawable("osgClouds::DepthCopy"), _texture(texture) {}
    DepthCopy(const DepthCopy& rhs, const osg::CopyOp& copyop) : PassDrawable(rhs, copyop), _texture(rhs._texture)
    {
    }
    META_Object(osgClouds, DepthCopy);
    DepthCopy() {}

    virtual void drawImplementation(osg::RenderInfo& renderInfo) const
    {
        osg::State& state = *renderInfo.getState();
        const osg::Viewport* viewport = state.getCurrentViewport();
        if (!viewport || !_texture.valid())
            return;
        state.setActiveTextureUnit(UNIT_SCENE_DEPTH);
        if (_depthBits < 0)
        {
            GLint bits = 0;
            glGetIntegerv(GL_DEPTH_BITS, &bits);
            _depthBits = bits;
            if (bits == 0)
            {
                // Nothing to copy: the texture becomes one texel at the far plane, which the
                // shader's clamped fetch reads for every pixel, so no ray is cut.
                OSG_NOTICE << "[osgClouds::CloudTechnique] this view's framebuffer has no depth buffer: the clouds "
                              "are not depth-tested against the scene"
                           << std::endl;
                osg::ref_ptr<osg::Image> far = new osg::Image;
                far->allocateImage(1, 1, 1, GL_DEPTH_COMPONENT, GL_FLOAT);
                *reinterpret_cast<float*>(far->data()) = 1.0f;
                _texture->setImage(far.get());
            }
        }
        if (_depthBits == 0)
        {
            _texture->apply(state);
            state.haveAppliedTextureAttribute(UNIT_SCENE_DEPTH, _texture.get());
            return;
        }
        _texture->copyTexImage2D(state, int(viewport->x()), int(viewport->y()), int(viewport->width()),
                                 int(viewport->height()));
    }

private:
    osg::ref_ptr<osg::Texture2D> _texture;
    // GL_DEPTH_BITS of the framebuffer this view draws into (-1: not asked yet).
    mutable int _depthBits = -1;
};

} // namespace

namespace detail
{
// One light volume's texture content, uploaded in slabs of levels (glTexSubImage3D into storage
// allocated once by glTexImage3D) each time the texture is applied, in every context that
// applies it. A context with no texture object yet (first use, or after a release) allocates the
// storage; the texture being drawn then gets the whole light at once, the one being filled gets
// storage only and its slabs after. The light is held, not copied: a LightVolume is immutable.
//
// A context that stopped drawing (its view turned away from the clouds, or stopped) must not
// hold back the others, nor the light (and the cloud shadows that come with it) when no view
// sees the clouds: complete() waits only for the contexts that applied either light texture
// within the last kStaleSeconds (ContextActivity, shared by the pair). A drawn texture that a
// context does not have whole (a returning one) is uploaded whole at its first apply, so no
// context ever draws part of a light.
using Clock = std::chrono::steady_clock;

/** When each context last applied a light texture of one pair. */
class ContextActivity : public osg::Referenced
{
public:
    void note(unsigned int contextID)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _applied[contextID] = Clock::now();
    }
    /** The contexts that applied one within the last seconds; false when none ever did. */
    bool active(double seconds, std::vector<unsigned int>& out) const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        const Clock::time_point now = Clock::now();
        const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
        out.clear();
        for (const auto& a : _applied)
            if (now - a.second <= span)
                out.push_back(a.first);
        return !_applied.empty();
    }
    void forget(unsigned int contextID)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _applied.erase(contextID);
    }
    void forgetAll()
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _applied.clear();
    }

private:
    mutable std::mutex _mutex;
    std::map<unsigned int, Clock::time_point> _applied;
};

class LightSubload : public osg::Texture3D::SubloadCallback
{
public:
    /** channels 1: the light's ln radiance (R32F, LightVolume::getLogRadiance); 4: its scattered
     *  light's two blocks of moments, one above the other (RGBA32F, nz the grid's levels times
     *  ScatteredLight::kBlocks). */
    LightSubload(int nx, int ny, int nz, int channels, ContextActivity* activity)
        : _nx(nx), _ny(ny), _nz(nz), _channels(channels), _activity(activity)
    {
    }

    /** A context that has applied neither texture of the pair for this long is not waited for. */
    static constexpr double kStaleSeconds = 1.0;

    /** The next light (the texture is no longer drawn until it is made the front one). */
    void setLight(const LightVolume* light, int slabs)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _light = light;
        ++_generation;
        _drawn = false;
        _levelsPerApply = std::max(1, (_nz + slabs - 1) / std::max(1, slabs));
    }

    /** True when every context that drew the clouds lately (applied a texture of the pair
     *  within kStaleSeconds) has all of the current light in this one, or none did (no view
     *  draws the clouds now); false before any context has applied either (the first light
     *  waits for its first view). */
    bool complete() const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        if (!_light.valid())
            return false;
        std::vector<unsigned int> active;
        if (!_activity->active(kStaleSeconds, active))
            return false;
        for (unsigned int contextID : active)
        {
            const auto p = _progress.find(contextID);
            if (p == _progress.end() || p->second.generation != _generation || p->second.levels < _nz)
                return false;
        }
        return true;
    }

    /** Whether this texture is the one drawn (its load() must give the whole light). */
    void setDrawn(bool drawn)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _drawn = drawn;
    }

    virtual void load(const osg::Texture3D& texture, osg::State& state) const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        const osg::GLExtensions* ext = state.get<osg::GLExtensions>();
        texture.setTextureSize(_nx, _ny, _nz);
        glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
        const bool whole = _drawn && _light.valid();
        ext->glTexImage3D(GL_TEXTURE_3D, 0, internalFormat(), _nx, _ny, _nz, 0, format(), GL_FLOAT,
                          whole ? data() : nullptr);
        Progress& p = _progress[state.getContextID()];
        p.generation = _generation;
        p.levels = whole ? _nz : 0;
        _activity->note(state.getContextID());
    }

    virtual void subload(const osg::Texture3D&, osg::State& state) const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        Progress& p = _progress[state.getContextID()];
        _activity->note(state.getContextID());
        if (p.generation != _generation)
        {
            p.generation = _generation;
            p.levels = 0;
        }
        if (!_light.valid() || p.levels >= _nz)
            return;
        // Drawn (a context returning after the others went on without it): all of it now.
        const int levels = _drawn ? _nz - p.levels : std::min(_levelsPerApply, _nz - p.levels);
        const std::size_t slab = std::size_t(_nx) * std::size_t(_ny);
        glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
        state.get<osg::GLExtensions>()->glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, p.levels, _nx, _ny, levels, format(),
                                                         GL_FLOAT, data() + slab * _channels * p.levels);
        p.levels += levels;
    }

    /** A context's texture object is gone (released): it will load() again. */
    void forget(unsigned int contextID)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _progress.erase(contextID);
    }
    void forgetAll()
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _progress.clear();
    }

    GLint internalFormat() const { return _channels == 4 ? GL_RGBA32F_ARB : GL_R32F; }
    GLenum format() const { return _channels == 4 ? GL_RGBA : GL_RED; }

private:
    const float* data() const
    {
        return _channels == 4 ? _light->getScattered().moments.data() : _light->getLogRadiance().data();
    }
    struct Progress
    {
        std::uint64_t generation = 0;
        int levels = 0;
    };
    const int _nx, _ny, _nz, _channels;
    const osg::ref_ptr<ContextActivity> _activity;
    mutable std::mutex _mutex;
    osg::ref_ptr<const LightVolume> _light;
    std::uint64_t _generation = 0;
    int _levelsPerApply = 1;
    bool _drawn = false;
    mutable std::map<unsigned int, Progress> _progress;
};

} // namespace detail

// Two light textures of one grid size: the front one is drawn, the back one receives the next
// light slab by slab; they swap once the back one is complete.
class CloudTechnique::LightBuffers : public osg::Referenced
{
public:
    LightBuffers(int nx, int ny, int nz, int channels = 1)
        : _nx(nx), _ny(ny), _nz(nz), _activity(new detail::ContextActivity)
    {
        for (int i = 0; i < 2; ++i)
        {
            _subload[i] = new detail::LightSubload(nx, ny, nz, channels, _activity.get());
            _texture[i] = new osg::Texture3D;
            _texture[i]->setTextureSize(nx, ny, nz);
            configureTexture3D(*_texture[i], _subload[i]->internalFormat(), _subload[i]->format());
            _texture[i]->setSubloadCallback(_subload[i].get());
        }
    }
    bool fits(const VolumeGrid& g, int blocks = 1) const { return g.nx == _nx && g.ny == _ny && g.nz * blocks == _nz; }
    detail::LightSubload* back() { return _subload[1 - _front].get(); }
    osg::Texture3D* backTexture() { return _texture[1 - _front.load()].get(); }
    osg::Texture3D* frontTexture() { return _texture[_front].get(); }
    /** The back one becomes the front one. The old front one stays drawn while it fades out
     *  (until the next light is handed to it). */
    void swap()
    {
        _front = 1 - _front;
        _subload[_front]->setDrawn(true);
    }

    void resizeGLObjectBuffers(unsigned int maxSize)
    {
        for (auto& t : _texture)
            t->resizeGLObjectBuffers(maxSize);
    }
    void releaseGLObjects(osg::State* state)
    {
        for (int i = 0; i < 2; ++i)
        {
            _texture[i]->releaseGLObjects(state);
            if (state)
                _subload[i]->forget(state->getContextID());
            else
                _subload[i]->forgetAll();
        }
        if (state)
            _activity->forget(state->getContextID());
        else
            _activity->forgetAll();
    }

private:
    const int _nx, _ny, _nz;
    const osg::ref_ptr<detail::ContextActivity> _activity;
    std::atomic<int> _front{0};
    osg::ref_ptr<osg::Texture3D> _texture[2];
    osg::ref_ptr<detail::LightSubload> _subload[2];
};

namespace
{
// Applies the back light texture once per draw of a view while a new light is on its way, so
// that its slabs reach the context (drawn in kDepthCopyBin, before the clouds; draws nothing).
class LightUploader : public PassDrawable
{
public:
    LightUploader(CloudTechnique::LightBuffers* buffers, CloudTechnique::LightBuffers* scattered)
        : PassDrawable("osgClouds::LightUploader"), _buffers(buffers), _scattered(scattered)
    {
    }
    LightUploader(const LightUploader& rhs, const osg::CopyOp& copyop)
        : PassDrawable(rhs, copyop), _buffers(rhs._buffers), _scattered(rhs._scattered)
    {
    }
    LightUploader() {}
    META_Object(osgClouds, LightUploader);

    virtual void drawImplementation(osg::RenderInfo& renderInfo) const
    {
        if (!_buffers.valid())
            return;
        osg::State& state = *renderInfo.getState();
        state.setActiveTextureUnit(UNIT_LIGHT_UPLOAD);
        upload(state, *_buffers);
        if (_scattered.valid())
            upload(state, *_scattered);
    }

private:
    static void upload(osg::State& state, CloudTechnique::LightBuffers& buffers)
    {
        // The other texture's storage too, the first time in this context (the first light, when
        // nothing is drawn yet): allocating 4 bytes a light cell later would cost a frame.
        osg::Texture3D* front = buffers.frontTexture();
        if (!front->getTextureObject(state.getContextID()))
            front->apply(state);
        osg::Texture3D* texture = buffers.backTexture();
        texture->apply(state);
        state.haveAppliedTextureAttribute(UNIT_LIGHT_UPLOAD, texture);
    }

    osg::ref_ptr<CloudTechnique::LightBuffers> _buffers;
    osg::ref_ptr<CloudTechnique::LightBuffers> _scattered;
};

// Reads its context's GL_MAX_3D_TEXTURE_SIZE (queried by OSG when the context was first made
// current) in the draw thread, where the context is current and its extensions are built.
class LimitProbe : public PassDrawable
{
public:
    explicit LimitProbe(CloudTechnique::ContextLimits* limits) : PassDrawable("osgClouds::LimitProbe"), _limits(limits) {}
    LimitProbe(const LimitProbe& rhs, const osg::CopyOp& copyop) : PassDrawable(rhs, copyop), _limits(rhs._limits) {}
    LimitProbe() {}
    META_Object(osgClouds, LimitProbe);

    virtual void drawImplementation(osg::RenderInfo& renderInfo) const
    {
        osg::State& state = *renderInfo.getState();
        const osg::GLExtensions* ext = state.get<osg::GLExtensions>();
        if (_limits.valid() && ext)
        {
            const GLubyte* renderer = glGetString(GL_RENDERER);
            _limits->note(state.getContextID(), ext->maxTexture3DSize,
                          renderer && CloudTechnique::isSoftwareRenderer(reinterpret_cast<const char*>(renderer)));
        }
    }

private:
    osg::ref_ptr<CloudTechnique::ContextLimits> _limits;
};

// The local frame's origin: the grid's lowest corner, origin + (0, 0, zLevels[0]) (the first
// level need not be at origin.z: heights above sea level). The shader's box is [0, u_boxSize] and
// its uniform-z sampling assumes the grid starts at local z = 0.
osg::Vec3d gridMinCorner(const VolumeGrid& g)
{
    return g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.empty() ? 0.0 : g.zLevels.front());
}

// Cells and inverse spacing of a grid; z as if uniform (the shader ignores it with
// CLOUDS_NONUNIFORM_Z).
osg::Vec3 cells(const VolumeGrid& g)
{
    return osg::Vec3(float(g.nx), float(g.ny), float(g.nz));
}

osg::Vec3 invSpacing(const VolumeGrid& g)
{
    return osg::Vec3(float(1.0 / g.dx), float(1.0 / g.dy),
                     float(g.nz / (g.zLevels.back() - g.zLevels.front())));
}

// The back faces of the box [0, size]: outward faces wound counter-clockwise seen from outside,
// so CullFace(FRONT) leaves the far side of the box.
} // namespace

// What the view pass's program did in each context: a program that failed to compile or link
// (a broken override on OSG_FILE_PATH) is seen at its first draw, with its log.
struct CloudTechnique::ProgramStatus : public osg::Referenced
{
    std::mutex mutex;
    bool failed = false;
    std::string log;
};

namespace
{
// Before drawing the box, asks whether the context's program (of the current defines) is in
// use; a failure is recorded once, with the shaders' and the linker's logs, for the next update
// to act on, and nothing is drawn.
class ProgramCheck : public osg::Drawable::DrawCallback
{
public:
    ProgramCheck(osg::Program* program, CloudTechnique::ProgramStatus* status) : _program(program), _status(status) {}

    void drawImplementation(osg::RenderInfo& renderInfo, const osg::Drawable* drawable) const override
    {
        // osg::Program::apply leaves the linked program of the current defines as the last
        // applied one, and none when it failed to link (falling back to fixed function).
        osg::State& state = *renderInfo.getState();
        if (!state.getLastAppliedProgramObject())
        {
            std::lock_guard<std::mutex> lock(_status->mutex);
            if (!_status->failed)
            {
                _status->failed = true;
                // Each shader's compiler output, then the linker's.
                for (unsigned int i = 0; i < _program->getNumShaders(); ++i)
                {
                    const osg::Shader* shader = _program->getShader(i);
                    osg::Shader::PerContextShader* pcs = shader->getPCS(state);
                    std::string log;
                    if (pcs && pcs->getInfoLog(log) && !log.empty())
                        _status->log += std::string(shader->getTypename()) + " shader " +
                                        shader->getName() + ":\n" + log + "\n";
                }
                std::string link;
                osg::Program::PerContextProgram* pcp = _program->getPCP(state);
                if (pcp && pcp->getInfoLog(link))
                    _status->log += "link: " + link;
            }
            return; // no draw with a broken program
        }
        drawable->drawImplementation(renderInfo);
    }

private:
    osg::ref_ptr<osg::Program> _program;
    osg::ref_ptr<CloudTechnique::ProgramStatus> _status;
};

osg::ref_ptr<osg::Geometry> makeBox(const osg::Vec3d& size)
{
    osg::ref_ptr<osg::Vec3Array> v = new osg::Vec3Array;
    auto corner = [&](int i, int j, int k)
    { v->push_back(osg::Vec3(float(i * size.x()), float(j * size.y()), float(k * size.z()))); };
    const int quads[6][4][3] = {{{0, 0, 0}, {0, 0, 1}, {0, 1, 1}, {0, 1, 0}},  // -x
                                {{1, 0, 0}, {1, 1, 0}, {1, 1, 1}, {1, 0, 1}},  // +x
                                {{0, 0, 0}, {1, 0, 0}, {1, 0, 1}, {0, 0, 1}},  // -y
                                {{0, 1, 0}, {0, 1, 1}, {1, 1, 1}, {1, 1, 0}},  // +y
                                {{0, 0, 0}, {0, 1, 0}, {1, 1, 0}, {1, 0, 0}},  // -z
                                {{0, 0, 1}, {1, 0, 1}, {1, 1, 1}, {0, 1, 1}}}; // +z
    for (const auto& quad : quads)
        for (const auto& c : quad)
            corner(c[0], c[1], c[2]);
    osg::ref_ptr<osg::Geometry> geometry = new osg::Geometry;
    geometry->setVertexArray(v.get());
    geometry->addPrimitiveSet(new osg::DrawArrays(GL_QUADS, 0, GLsizei(v->size())));
    geometry->setUseDisplayList(false);
    geometry->setUseVertexBufferObjects(true);
    return geometry;
}
} // namespace

CloudTechnique::CloudTechnique()
{
    _transform = new osg::MatrixTransform;
    _limitProbe = new LimitProbe(_contextLimits.get());
    buildStateSet();
}

CloudTechnique::CloudTechnique(const CloudTechnique& rhs, const osg::CopyOp& copyop)
    : osg::Object(rhs, copyop), _settings(rhs._settings), _sceneDepth(rhs._sceneDepth), _inside(rhs._inside)
{
    // GL objects are never shared between techniques: the copy builds its own from the same
    // (immutable) volume and light.
    _transform = new osg::MatrixTransform;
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
    _error = "the cloud shader (clouds_raycast.vert/.frag, embedded or overridden on OSG_FILE_PATH) failed to "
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
    _msParams = new osg::Uniform("u_msParams", osg::Vec3(float(_settings.msEnergy), float(_settings.msExtinction),
                                                         float(_settings.msAnisotropy)));
    _stateSet->addUniform(_msOctaves.get());
    _stateSet->addUniform(_msParams.get());
    _scatteredEvery = new osg::Uniform("u_scatteredEvery", _settings.scatteredEvery);
    _stateSet->addUniform(_scatteredEvery.get());
    _sunColor = new osg::Uniform("u_sunColor", osg::Vec3(_sunColorValue));
    _skyColor = new osg::Uniform("u_skyColor", osg::Vec3(_skyColorValue));
    for (osg::Uniform* u : {_steps.get(), _stepCells.get(), _ambient.get(), _jitterSeed.get(), _earlyExit.get(),
                            _boxMin.get(), _boxMax.get(), _sunColor.get(), _skyColor.get()})
        _stateSet->addUniform(u);
    setSceneDepth(_sceneDepth);
    setRenderSettings(_settings);
}

void CloudTechnique::setColors(const osg::Vec3d& sun, const osg::Vec3d& sky)
{
    auto usable = [](const osg::Vec3d& c) {
        for (int i = 0; i < 3; ++i)
            if (!std::isfinite(c[i]) || c[i] < 0.0 || c[i] > 1e3)
                return false;
        return true;
    };
    if (!usable(sun) || !usable(sky))
    {
        OSG_WARN << LC << "sun colour (" << sun.x() << ", " << sun.y() << ", " << sun.z() << ") or sky colour ("
                 << sky.x() << ", " << sky.y() << ", " << sky.z()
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

void CloudTechnique::setRenderSettings(const ReferenceRenderSettings& settings)
{
    const std::string error = settings.validate();
    if (!error.empty())
    {
        OSG_WARN << LC << "render settings refused, keeping the previous ones: " << error << std::endl;
        return;
    }
    const bool skipChanged = settings.skipEmpty != _settings.skipEmpty || settings.skipBlock != _settings.skipBlock;
    _settings = settings;
    _steps->set(_settings.steps);
    _stepCells->set(float(_settings.stepCells));
    _ambient->set(float(_settings.ambient));
    _jitterSeed->set(static_cast<unsigned int>(_settings.jitterSeed));
    _earlyExit->set(float(_settings.earlyExitTransmittance));
    _msOctaves->set(_settings.msOctaves);
    _scatteredEvery->set(_settings.scatteredEvery);
    _msParams->set(osg::Vec3(float(_settings.msEnergy), float(_settings.msExtinction), float(_settings.msAnisotropy)));
    if (skipChanged || !_settings.skipEmpty)
        updateEmptySpace();
    updateBounds();
    updateDefines();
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
    _stateSet->addUniform(new osg::Uniform("u_skipCellSize", osg::Vec3(float(e.sizeX), float(e.sizeY), sizeZ)));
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
    define("CLOUDS_NONUNIFORM_Z", _nonUniformZ);
    define("CLOUDS_SKIP_EMPTY", _skipMax.valid());
    define("CLOUDS_SKIP_ZERO_SAMPLES", _settings.skipZeroSamples);
    define("CLOUDS_SCENE_DEPTH", _sceneDepth);
    define("CLOUDS_SEPARATE_WEIGHTS", _separateWeights);
    define("CLOUDS_LIGHT_BLEND", _blendFrame > 0);
    define("CLOUDS_MS_OCTAVES", _settings.msOctaves > 0);
    define("CLOUDS_SCATTERED", _scattered);
    define("CLOUDS_TINT", _sunColorValue != osg::Vec3d(1.0, 1.0, 1.0) || _skyColorValue != osg::Vec3d(1.0, 1.0, 1.0));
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
    updateBounds();
    updateDefines();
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
    updateBounds();
    updateDefines();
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
        scattered ? _scatteredBuffers.valid() && _scatteredBuffers->fits(sg, ScatteredLight::kBlocks) : !_scatteredBuffers.valid();
    if (!_lightBuffers.valid() || !_lightBuffers->fits(lg) || !scatteredFits)
    {
        _lightBuffers = new LightBuffers(lg.nx, lg.ny, lg.nz);
        _scatteredBuffers = scattered ? new LightBuffers(sg.nx, sg.ny, sg.nz * ScatteredLight::kBlocks, 4) : nullptr;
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
        osg::Vec3d previousSun = _light->getSunDirection();
        previousSun.normalize();
        _stateSet->addUniform(new osg::Uniform("u_sunDirectionPrevious", osg::Vec3(previousSun)));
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
        osg::Vec3d sun = _pendingLight->getSunDirection();
        sun.normalize();
        _stateSet->addUniform(new osg::Uniform("u_sunDirectionPrevious", osg::Vec3(sun)));
        _stateSet->setTextureAttribute(UNIT_LIGHT_PREVIOUS, _lightBuffers->frontTexture());
        updateDefines();
    }
    const LightVolume* light = _pendingLight.get();
    const VolumeGrid& g = _volume->getGrid();
    const VolumeGrid& lg = light->getGrid();
    osg::Vec3d sun = light->getSunDirection();
    sun.normalize();
    _stateSet->addUniform(new osg::Uniform("u_sunDirection", osg::Vec3(sun)));
    _stateSet->addUniform(new osg::Uniform("u_lightOrigin", osg::Vec3(gridMinCorner(lg) - gridMinCorner(g))));
    _stateSet->addUniform(new osg::Uniform("u_lightCells", cells(lg)));
    _stateSet->addUniform(new osg::Uniform("u_lightInvSpacing", invSpacing(lg)));
    const bool scattered = _scatteredBuffers.valid();
    const VolumeGrid& sg = light->getScattered().grid;
    if (scattered)
    {
        _stateSet->addUniform(new osg::Uniform("u_scatteredOrigin", osg::Vec3(gridMinCorner(sg) - gridMinCorner(g))));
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
        slot.stateSet->addUniform(slot.eyeLocal.get());
        slot.stateSet->addUniform(slot.viewport.get());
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
    for (const char* name : {"llvmpipe", "softpipe", "software rasterizer", "swiftshader", "apple software renderer",
                             "gdi generic", "microsoft basic render driver"})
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
    const std::uint64_t bytes = std::uint64_t(nx) * std::uint64_t(ny) * std::uint64_t(nz) * 4u * sizeof(float);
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
    for (osg::Texture* t : {static_cast<osg::Texture*>(_skipMax.get()), static_cast<osg::Texture*>(_skipZ.get())})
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
