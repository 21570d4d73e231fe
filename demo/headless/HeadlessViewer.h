/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// Headless rendering with OSMesa for the CloudNode tests, the bench's render subcommand and the
// demo's --headless mode: an OSMesa compatibility-profile context, an osgViewer::Viewer embedded
// in it, frame readback (8-bit and float), frame timing, GL error counts and PNG output.
//
// Link trap (shared/docs/DESIGN.md): OSG resolves GL entry points from the libraries already
// loaded (dlsym(RTLD_DEFAULT, ...)), so an executable using this must link libOSMesa and must not
// link libGL (no OpenGL::GL). Linking osgclouds_headless first in target_link_libraries puts
// libOSMesa first among the executable's NEEDED entries; libGL.so.1 still gets loaded (libosg
// needs it), but one level deeper, so OSMesa's gl* symbols win. tests/check_osmesa_link.cmake
// checks a finished executable.
//
// Readback: osg::Image::readPixels (glReadPixels) from the front buffer after the frame rather
// than in a final draw callback: the harness owns its context and renders single-threaded, so
// the finished frame stays there and can be read more than once, in either format. Real float
// values need the GL_FLOAT colour buffer (Settings::colorType); an RTT camera with a GL_RGBA32F
// attachment gives them too, but changes the host's camera set-up, which the clouds must not.
//
// GL errors: OSG's own once-a-frame glGetError checks would swallow errors before the harness
// sees them, so they are switched off (unless OSG_GL_ERROR_CHECKING is set) and so is the
// viewer's precompile of a new scene; then glGetError after each frame sees every error. GL
// keeps one pending error per kind until read, so a frame counts each kind at most once.
#ifndef OSGCLOUDS_HEADLESS_VIEWER_H
#define OSGCLOUDS_HEADLESS_VIEWER_H

#include <osg/Image>
#include <osg/Referenced>
#include <osg/ref_ptr>
#include <osgViewer/Viewer>

#include <string>
#include <vector>

// OSMesa's context handle (GL/osmesa.h), kept out of this header.
struct osmesa_context;

namespace headless
{

/** Wall-clock times of the timed frames of one run (milliseconds, each frame including glFinish)
 *  and the GL errors raised during the run. Times are NaN when no frame was timed. */
struct FrameStats
{
    unsigned int warmupFrames = 0;
    unsigned int frames = 0;
    double minMs = 0.0;
    double medianMs = 0.0;
    double p95Ms = 0.0;
    double maxMs = 0.0;
    double meanMs = 0.0;
    unsigned int glErrors = 0;
    std::string firstGLError;
    /** The timed frames in the order they were rendered. */
    std::vector<double> frameMs;
};

/** Summarises frame times: median (mean of the middle two for an even count), p95 by nearest
 *  rank (the ceil(0.95 n)-th smallest), so min <= median <= p95 <= max always holds. */
FrameStats summarizeFrameTimes(const std::vector<double>& frameMs);

/** A name for a glGetError code, e.g. "GL_INVALID_ENUM (0x0500)". */
std::string glErrorName(unsigned int error);

/** An OSMesa context with an osgViewer::Viewer embedded in it, rendering into an off-screen
 *  buffer with no display. Single-threaded; every call makes its own context current first, so
 *  several may live at once and be used in turn from one thread. Check valid() after
 *  construction: failures are reported by getError() and logged, never thrown. */
class HeadlessViewer : public osg::Referenced
{
public:
    struct Settings
    {
        int width = 640;
        int height = 480;
        /** The OSMesa colour buffer: GL_UNSIGNED_BYTE (8 bits a channel, what a window gives) or
         *  GL_FLOAT (32-bit float a channel, unclamped: readFloat() then returns real values). */
        GLenum colorType = GL_UNSIGNED_BYTE;
        /** 0, 16, 24 or 32. */
        int depthBits = 24;
        /** 0 or 8. */
        int stencilBits = 8;
        /** Requested compatibility-profile version; 3.3 is tried when this one is refused. */
        int glMajor = 4;
        int glMinor = 5;
    };

    /** 640x480, 8-bit colour, 24-bit depth, 8-bit stencil, GL 4.5 compatibility. */
    HeadlessViewer();
    explicit HeadlessViewer(const Settings& settings);

    /** True when the context and the viewer are ready to render. */
    bool valid() const { return _context != nullptr && _viewer.valid(); }
    /** Why the harness is not valid (empty when it is). */
    const std::string& getError() const { return _error; }
    const Settings& getSettings() const { return _settings; }

    /** The embedded viewer. Do not keep a reference past the harness: close() shuts it down. */
    osgViewer::Viewer* getViewer() { return _viewer.get(); }
    /** The viewer's master camera (null when not valid). */
    osg::Camera* getCamera() { return _viewer.valid() ? _viewer->getCamera() : nullptr; }
    void setSceneData(osg::Node* node);

    /** GL_VERSION, e.g. "4.5 (Compatibility Profile) Mesa 22.3.6". */
    const std::string& getGLVersion() const { return _glVersion; }
    const std::string& getGLRenderer() const { return _glRenderer; }
    /** GL_MAX_3D_TEXTURE_SIZE of the context (what CloudTechnique reads in its draw). */
    int getMax3DTextureSize() const { return _max3DTextureSize; }
    int getGLMajor() const { return _glMajor; }
    int getGLMinor() const { return _glMinor; }
    /** True when GL_CONTEXT_PROFILE_MASK says compatibility profile. */
    bool isCompatibilityProfile() const { return _compatibilityProfile; }
    /** True when the requested version was refused and 3.3 was created instead. */
    bool usedFallbackVersion() const { return _usedFallback; }
    /** The shared library the GL entry points resolve to (OSG looks them up the same way). */
    const std::string& getGLLibrary() const { return _glLibrary; }

    /** Renders one frame (viewer frame, then glFinish) and checks for GL errors. False when the
     *  harness is not valid; GL errors are counted, not returned. */
    bool renderFrame(double simulationTime = USE_REFERENCE_TIME);
    /** Wall-clock time of the last renderFrame(), milliseconds, glFinish included. */
    double getLastFrameMs() const { return _lastFrameMs; }

    /** Renders warmup frames untimed, then frames timed one by one (wall clock around the viewer
     *  frame and glFinish, so the GPU work is counted; the GL error check is outside the timed
     *  part). Returns frames == 0 when the harness is not valid. */
    FrameStats timeFrames(unsigned int warmup, unsigned int frames);

    /** The last frame as GL_RGBA / GL_UNSIGNED_BYTE, origin bottom left (row 0 is the bottom of
     *  the frame, as in GL); null when not valid. */
    osg::ref_ptr<osg::Image> readRGBA8();
    /** The last frame as GL_RGBA / GL_FLOAT, origin bottom left. Real float values only with a
     *  GL_FLOAT colour buffer; from a GL_UNSIGNED_BYTE buffer the values are multiples of 1/255. */
    osg::ref_ptr<osg::Image> readFloat();
    /** Writes the last frame as an 8-bit RGBA PNG. False (and logged) on failure. */
    bool writePNG(const std::string& path);
    /** Writes an 8-bit image through osgDB (the format follows the extension). A float image is
     *  refused: the png plugin writes 8 and 16 bit only. False (and logged) on failure. */
    static bool writeImage(const osg::Image& image, const std::string& path, std::string* error = nullptr);

    /** GL errors seen since construction (or resetGLErrors()), after setup and after each frame. */
    unsigned int getGLErrorCount() const { return _glErrorCount; }
    /** GL errors seen by every harness of this process, less those that resetGLErrors() took
     *  back (a test that raises errors on purpose resets them): the test suites fail a run that
     *  ends with any (tests/support/NoGLErrors.cpp). */
    static unsigned int getProcessGLErrorCount();
    /** The first of those, e.g. "GL_INVALID_ENUM (0x0500) after frame 3"; empty when none. */
    const std::string& getFirstGLError() const { return _firstGLError; }
    void resetGLErrors();

    /** Shuts down: with the context current, the viewer's graphics context is closed (releasing
     *  and deleting the scene's GL objects of this context), then the OSMesa context is
     *  destroyed. Idempotent; the destructor calls it. */
    void close();

protected:
    ~HeadlessViewer() override;

private:
    HeadlessViewer(const HeadlessViewer&) = delete;
    HeadlessViewer& operator=(const HeadlessViewer&) = delete;

    bool validateSettings();
    bool createContext();
    bool makeCurrent();
    bool queryContext();
    void setUpViewer();
    double frameAndFinish(double simulationTime);
    /** Drains glGetError; returns the first error of this check ("" when none). */
    std::string checkGLErrors(const std::string& when);
    osg::ref_ptr<osg::Image> readImage(GLenum type);
    void fail(const std::string& message);

    Settings _settings;
    std::string _error;
    osmesa_context* _context = nullptr;
    std::vector<unsigned char> _buffer;
    osg::ref_ptr<osgViewer::Viewer> _viewer;
    osg::ref_ptr<osgViewer::GraphicsWindowEmbedded> _window;

    std::string _glVersion;
    std::string _glRenderer;
    GLint _max3DTextureSize = 0;
    std::string _glLibrary;
    int _glMajor = 0;
    int _glMinor = 0;
    bool _compatibilityProfile = false;
    bool _usedFallback = false;

    unsigned int _frameNumber = 0;
    double _lastFrameMs = 0.0;
    unsigned int _glErrorCount = 0;
    std::string _firstGLError;
};

} // namespace headless

#endif
