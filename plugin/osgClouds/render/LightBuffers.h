// The light's textures (private to the node kit): each light volume uploaded in slabs of levels
// into the back one of two textures while the front one is drawn, in every context that draws
// it, and the drawable that applies the back one in each view (CloudTechnique::setLight).
#ifndef OSGCLOUDS_LIGHTBUFFERS_H
#define OSGCLOUDS_LIGHTBUFFERS_H

#include "render/RenderPasses.h"

#include <osgClouds/CloudTechnique>
#include <osgClouds/LightVolume>

#include <atomic>
#include <chrono>
#include <map>
#include <mutex>
#include <vector>

namespace osgClouds
{

namespace detail
{
using namespace render;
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

/** State kept per graphics context under one mutex, with what every holder of it needs: a
 *  released context forgotten (it starts again from nothing), or all of them. */
template <class T> class PerContext
{
public:
    void forget(unsigned int contextID)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _perContext.erase(contextID);
    }
    void forgetAll()
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _perContext.clear();
    }

protected:
    mutable std::mutex _mutex;
    mutable std::map<unsigned int, T> _perContext;
};

/** When each context last applied a light texture of one pair. */
class ContextActivity : public osg::Referenced, public PerContext<Clock::time_point>
{
public:
    void note(unsigned int contextID)
    {
        std::lock_guard<std::mutex> lock(_mutex);
        _perContext[contextID] = Clock::now();
    }
    /** The contexts that applied one within the last seconds; false when none ever did. */
    bool active(double seconds, std::vector<unsigned int>& out) const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        const Clock::time_point now = Clock::now();
        const auto span = std::chrono::duration_cast<Clock::duration>(std::chrono::duration<double>(seconds));
        out.clear();
        for (const auto& a : _perContext)
            if (now - a.second <= span)
                out.push_back(a.first);
        return !_perContext.empty();
    }
};

/** A context's progress through a texture's current light. */
struct UploadProgress
{
    /** The upload (of LightSubload's count) the levels count for. */
    std::uint64_t upload = 0;
    int levels = 0;
};

class LightSubload : public osg::Texture3D::SubloadCallback, public PerContext<UploadProgress>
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
        ++_upload;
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
            const auto p = _perContext.find(contextID);
            if (p == _perContext.end() || p->second.upload != _upload || p->second.levels < _nz)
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
        UploadProgress& p = _perContext[state.getContextID()];
        p.upload = _upload;
        p.levels = whole ? _nz : 0;
        _activity->note(state.getContextID());
    }

    virtual void subload(const osg::Texture3D&, osg::State& state) const
    {
        std::lock_guard<std::mutex> lock(_mutex);
        UploadProgress& p = _perContext[state.getContextID()];
        _activity->note(state.getContextID());
        if (p.upload != _upload)
        {
            p.upload = _upload;
            p.levels = 0;
        }
        if (!_light.valid() || p.levels >= _nz)
            return;
        // Drawn (a context returning after the others went on without it): all of it now.
        const int levels = _drawn ? _nz - p.levels : std::min(_levelsPerApply, _nz - p.levels);
        const std::size_t slab = std::size_t(_nx) * std::size_t(_ny);
        glPixelStorei(GL_UNPACK_ALIGNMENT, 4);
        state.get<osg::GLExtensions>()->glTexSubImage3D(GL_TEXTURE_3D, 0, 0, 0, p.levels, _nx, _ny, levels,
                                                        format(), GL_FLOAT,
                                                        data() + slab * _channels * p.levels);
        p.levels += levels;
    }

    // forget(contextID): a context's texture object is gone (released): it will load() again.

    GLint internalFormat() const { return _channels == 4 ? GL_RGBA32F_ARB : GL_R32F; }
    GLenum format() const { return _channels == 4 ? GL_RGBA : GL_RED; }

private:
    const float* data() const
    {
        return _channels == 4 ? _light->getScattered().moments.data() : _light->getLogRadiance().data();
    }
    const int _nx, _ny, _nz, _channels;
    const osg::ref_ptr<ContextActivity> _activity;
    osg::ref_ptr<const LightVolume> _light;
    /** Counts the lights given to this texture, so that a context's progress of an earlier one is
     *  not taken for this one's (the lights' own generations are the LightingEngine's). */
    std::uint64_t _upload = 0;
    int _levelsPerApply = 1;
    bool _drawn = false;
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
            render::configureTexture3D(*_texture[i], _subload[i]->internalFormat(), _subload[i]->format());
            _texture[i]->setSubloadCallback(_subload[i].get());
        }
    }
    bool fits(const VolumeGrid& g, int blocks = 1) const
    {
        return g.nx == _nx && g.ny == _ny && g.nz * blocks == _nz;
    }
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

namespace render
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

} // namespace render

} // namespace osgClouds

#endif
