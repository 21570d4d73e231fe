// The clouds' render passes and textures (private to the node kit): the texture units the view
// pass reads, the 3-D and 1-D textures it samples, the drawables that do GL work of their own in
// kDepthCopyBin (the scene depth's copy, the context's limits), and the grid's frame for the
// shader's uniforms.
#ifndef OSGCLOUDS_RENDERPASSES_H
#define OSGCLOUDS_RENDERPASSES_H

#include <osgClouds/CloudTechnique>
#include <osgClouds/CloudVolume>

#include <osg/Drawable>
#include <osg/GLExtensions>
#include <osg/Image>
#include <osg/Notify>
#include <osg/Texture1D>
#include <osg/Texture2D>
#include <osg/Texture3D>
#include <osg/Viewport>

#include <atomic>
#include <map>
#include <mutex>
#include <string>
#include <vector>

namespace osgClouds
{

// The limits of the contexts seen so far (thread-safe: written in draw, read in cull).
class CloudTechnique::ContextLimits : public osg::Referenced
{
public:
    void note(unsigned int contextID, int limit, bool softwareRenderer);
    bool known(unsigned int contextID) const;
    int smallest() const { return _smallest.load(); }
    /** A context that draws the clouds is a software rasterizer. */
    bool software() const { return _software.load(); }

private:
    mutable std::mutex _mutex;
    std::map<unsigned int, int> _limits;
    std::atomic<int> _smallest{0};
    std::atomic<bool> _software{false};
};

namespace render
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
    UNIT_SCATTERED_Z = 12,
    /** CLOUDS_DETAIL: the detail noise. */
    UNIT_DETAIL = 13
};

// The render bin of the depth copy: after the opaque bins, before the clouds' transparent bin 10.
const int kDepthCopyBin = 9;

// GL_LINEAR without mipmaps, CLAMP_TO_EDGE on every axis, float source data, no power-of-two
// resize (the shader's coordinates (f + 0.5) / n assume the texel count is the cell count).
inline void configureTexture3D(osg::Texture3D& texture, GLint internalFormat, GLenum sourceFormat)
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

inline osg::ref_ptr<osg::Texture3D> makeTexture3D(osg::Image* image, GLint internalFormat)
{
    osg::ref_ptr<osg::Texture3D> texture = new osg::Texture3D(image);
    configureTexture3D(*texture, internalFormat, image->getPixelFormat());
    texture->setUnRefImageDataAfterApply(false);
    return texture;
}

inline osg::ref_ptr<osg::Image> makeFloatImage(int s, int t, int r, GLenum pixelFormat)
{
    osg::ref_ptr<osg::Image> image = new osg::Image;
    image->allocateImage(s, t, r, pixelFormat, GL_FLOAT);
    image->setPacking(1);
    return image;
}

// A 1-D R32F texture of values, read with texelFetch only, so the filter never applies; NEAREST
// keeps the texture complete.
inline osg::ref_ptr<osg::Texture1D> makeTable(const std::vector<double>& values)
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
inline osg::ref_ptr<osg::Texture1D> makeLevelCentres(const VolumeGrid& g, double originZ)
{
    std::vector<double> centres(std::size_t(g.nz));
    for (int k = 0; k < g.nz; ++k)
        centres[std::size_t(k)] = g.origin.z() - originZ + 0.5 * (g.zLevels[k] + g.zLevels[k + 1]);
    return makeTable(centres);
}

// The opaque scene's depth of one view, copied from the framebuffer before the clouds draw.
inline osg::ref_ptr<osg::Texture2D> makeDepthTexture()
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
    DepthCopy(const DepthCopy& rhs, const osg::CopyOp& copyop)
        : PassDrawable(rhs, copyop), _texture(rhs._texture)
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
                OSG_NOTICE
                    << "[osgClouds::CloudTechnique] this view's framebuffer has no depth buffer: the clouds "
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

// Reads its context's GL_MAX_3D_TEXTURE_SIZE (queried by OSG when the context was first made
// current) in the draw thread, where the context is current and its extensions are built.
class LimitProbe : public PassDrawable
{
public:
    explicit LimitProbe(CloudTechnique::ContextLimits* limits)
        : PassDrawable("osgClouds::LimitProbe"), _limits(limits)
    {
    }
    LimitProbe(const LimitProbe& rhs, const osg::CopyOp& copyop)
        : PassDrawable(rhs, copyop), _limits(rhs._limits)
    {
    }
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
                          renderer &&
                              CloudTechnique::isSoftwareRenderer(reinterpret_cast<const char*>(renderer)));
        }
    }

private:
    osg::ref_ptr<CloudTechnique::ContextLimits> _limits;
};

// The local frame's origin: the grid's lowest corner, origin + (0, 0, zLevels[0]) (the first
// level need not be at origin.z: heights above sea level). The shader's box is [0, u_boxSize] and
// its uniform-z sampling assumes the grid starts at local z = 0.
inline osg::Vec3d gridMinCorner(const VolumeGrid& g)
{
    return g.origin + osg::Vec3d(0.0, 0.0, g.zLevels.empty() ? 0.0 : g.zLevels.front());
}

// Cells and inverse spacing of a grid; z as if uniform (the shader ignores it with
// CLOUDS_NONUNIFORM_Z).
inline osg::Vec3 cells(const VolumeGrid& g)
{
    return osg::Vec3(float(g.nx), float(g.ny), float(g.nz));
}

inline osg::Vec3 invSpacing(const VolumeGrid& g)
{
    return osg::Vec3(float(1.0 / g.dx), float(1.0 / g.dy),
                     float(g.nz / (g.zLevels.back() - g.zLevels.front())));
}

} // namespace render
} // namespace osgClouds

#endif
