/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include "HeadlessViewer.h"

// GL/osmesa.h declares the gl* entry points through GL/gl.h; every GL call in this file binds to
// libOSMesa as long as the executable links it before (or instead of) libGL.
#include <GL/osmesa.h>
#include <GL/glext.h>

#include <osg/GLExtensions>
#include <osg/os_utils>
#include <osg/Notify>
#include <osgViewer/Renderer>
#include <osgDB/WriteFile>

#include <dlfcn.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <new>
#include <sstream>

#define LC "[osgClouds::Headless] "

namespace headless
{

namespace
{
// The largest side accepted before asking OSMesa, which itself refuses sides above its
// OSMESA_MAX_WIDTH / OSMESA_MAX_HEIGHT (16384 for llvmpipe): keeps width * height * 16 bytes
// well inside size_t and the buffer allocation honest.
const int kMaxSide = 16384;

// glGetError can keep returning errors (one flag per kind, GL_CONTEXT_LOST forever); stop after
// this many in one check so a broken context cannot hang the loop.
const unsigned int kMaxErrorsPerCheck = 64;

std::string libraryOf(const char* symbol)
{
    // The lookup OSG itself does for GL entry points (osg::getGLExtensionFuncPtr on Linux).
    void* address = dlsym(RTLD_DEFAULT, symbol);
    if (!address)
        return std::string("(") + symbol + " not found)";
    Dl_info info;
    if (dladdr(address, &info) == 0 || !info.dli_fname)
        return "(unknown library)";
    return info.dli_fname;
}
} // namespace

FrameStats summarizeFrameTimes(const std::vector<double>& frameMs)
{
    FrameStats stats;
    stats.frames = static_cast<unsigned int>(frameMs.size());
    stats.frameMs = frameMs;
    if (frameMs.empty())
    {
        const double nan = std::numeric_limits<double>::quiet_NaN();
        stats.minMs = stats.medianMs = stats.p95Ms = stats.maxMs = stats.meanMs = nan;
        return stats;
    }
    std::vector<double> sorted(frameMs);
    std::sort(sorted.begin(), sorted.end());
    const std::size_t n = sorted.size();
    stats.minMs = sorted.front();
    stats.maxMs = sorted.back();
    stats.medianMs = (n % 2 == 1) ? sorted[n / 2] : 0.5 * (sorted[n / 2 - 1] + sorted[n / 2]);
    // Nearest rank: the smallest time with at least 95 % of the frames at or below it. It never
    // falls below the median's upper middle element, so median <= p95 holds for every n.
    std::size_t rank = static_cast<std::size_t>(std::ceil(0.95 * static_cast<double>(n)));
    stats.p95Ms = sorted[std::min(n, std::max<std::size_t>(rank, 1)) - 1];
    double sum = 0.0;
    for (double t : sorted)
        sum += t;
    stats.meanMs = sum / static_cast<double>(n);
    return stats;
}

std::string glErrorName(unsigned int error)
{
    const char* name = nullptr;
    switch (error)
    {
    case GL_INVALID_ENUM:
        name = "GL_INVALID_ENUM";
        break;
    case GL_INVALID_VALUE:
        name = "GL_INVALID_VALUE";
        break;
    case GL_INVALID_OPERATION:
        name = "GL_INVALID_OPERATION";
        break;
    case GL_STACK_OVERFLOW:
        name = "GL_STACK_OVERFLOW";
        break;
    case GL_STACK_UNDERFLOW:
        name = "GL_STACK_UNDERFLOW";
        break;
    case GL_OUT_OF_MEMORY:
        name = "GL_OUT_OF_MEMORY";
        break;
    case GL_INVALID_FRAMEBUFFER_OPERATION:
        name = "GL_INVALID_FRAMEBUFFER_OPERATION";
        break;
    case GL_CONTEXT_LOST:
        name = "GL_CONTEXT_LOST";
        break;
    default:
        name = "unknown GL error";
        break;
    }
    char code[16];
    std::snprintf(code, sizeof(code), "0x%04X", error);
    return std::string(name) + " (" + code + ")";
}

HeadlessViewer::HeadlessViewer() : HeadlessViewer(Settings()) {}

HeadlessViewer::HeadlessViewer(const Settings& settings) : _settings(settings)
{
    if (!validateSettings() || !createContext())
        return;
    if (!queryContext())
    {
        close();
        return;
    }
    setUpViewer();
    if (!valid())
    {
        close();
        return;
    }
    // Errors raised while OSG set itself up count like any other.
    checkGLErrors("setup");
}

HeadlessViewer::~HeadlessViewer()
{
    close();
}

void HeadlessViewer::fail(const std::string& message)
{
    _error = message;
    OSG_WARN << LC << message << std::endl;
}

bool HeadlessViewer::validateSettings()
{
    const Settings& s = _settings;
    std::ostringstream problem;
    if (s.width < 1 || s.width > kMaxSide || s.height < 1 || s.height > kMaxSide)
        problem << "width and height must be in [1, " << kMaxSide << "], got " << s.width << "x" << s.height;
    else if (s.colorType != GL_UNSIGNED_BYTE && s.colorType != GL_FLOAT)
        problem << "colorType must be GL_UNSIGNED_BYTE or GL_FLOAT, got 0x" << std::hex << s.colorType;
    else if (s.depthBits != 0 && s.depthBits != 16 && s.depthBits != 24 && s.depthBits != 32)
        problem << "depthBits must be 0, 16, 24 or 32, got " << s.depthBits;
    else if (s.stencilBits != 0 && s.stencilBits != 8)
        problem << "stencilBits must be 0 or 8, got " << s.stencilBits;
    else if (s.glMajor < 1 || s.glMinor < 0)
        problem << "GL version " << s.glMajor << "." << s.glMinor << " is not a version";
    if (problem.str().empty())
        return true;
    fail(problem.str());
    return false;
}

bool HeadlessViewer::createContext()
{
    // OSG 3.6.5 on Debian is a GL2 / compatibility build: a core-profile context breaks it, so
    // only compatibility profiles are asked for.
    auto create = [this](int major, int minor)
    {
        const int attribs[] = {OSMESA_FORMAT,
                               OSMESA_RGBA,
                               OSMESA_DEPTH_BITS,
                               _settings.depthBits,
                               OSMESA_STENCIL_BITS,
                               _settings.stencilBits,
                               OSMESA_ACCUM_BITS,
                               0,
                               OSMESA_PROFILE,
                               OSMESA_COMPAT_PROFILE,
                               OSMESA_CONTEXT_MAJOR_VERSION,
                               major,
                               OSMESA_CONTEXT_MINOR_VERSION,
                               minor,
                               0};
        return OSMesaCreateContextAttribs(attribs, nullptr);
    };

    const int major = _settings.glMajor;
    const int minor = _settings.glMinor;
    _context = create(major, minor);
    if (!_context && (major > 3 || (major == 3 && minor > 3)))
    {
        OSG_NOTICE << LC << "OSMesa refused a " << major << "." << minor
                   << " compatibility-profile context; falling back to 3.3" << std::endl;
        _context = create(3, 3);
        _usedFallback = _context != nullptr;
    }
    if (!_context)
    {
        std::ostringstream message;
        message << "OSMesa could not create a compatibility-profile context (asked for " << major << "."
                << minor << (_usedFallback ? "" : ", then 3.3") << ", " << _settings.depthBits
                << " depth bits, " << _settings.stencilBits << " stencil bits)";
        fail(message.str());
        return false;
    }

    // OSMesaMakeCurrent itself does not check the size against what the driver can render.
    GLint maxWidth = 0;
    GLint maxHeight = 0;
    OSMesaGetIntegerv(OSMESA_MAX_WIDTH, &maxWidth);
    OSMesaGetIntegerv(OSMESA_MAX_HEIGHT, &maxHeight);
    if ((maxWidth > 0 && _settings.width > maxWidth) || (maxHeight > 0 && _settings.height > maxHeight))
    {
        std::ostringstream message;
        message << _settings.width << "x" << _settings.height << " is larger than OSMesa's largest buffer, "
                << maxWidth << "x" << maxHeight;
        fail(message.str());
        close();
        return false;
    }

    const std::size_t bytesPerChannel = _settings.colorType == GL_FLOAT ? sizeof(GLfloat) : 1;
    try
    {
        _buffer.assign(std::size_t(_settings.width) * std::size_t(_settings.height) * 4 * bytesPerChannel, 0);
    }
    catch (const std::bad_alloc&)
    {
        std::ostringstream message;
        message << "cannot allocate the " << _settings.width << "x" << _settings.height << " colour buffer";
        fail(message.str());
        close();
        return false;
    }
    if (!makeCurrent())
    {
        close();
        return false;
    }
    return true;
}

bool HeadlessViewer::makeCurrent()
{
    if (!_context)
        return false;
    if (OSMesaGetCurrentContext() == _context)
        return true;
    if (!OSMesaMakeCurrent(_context, _buffer.data(), _settings.colorType, _settings.width, _settings.height))
    {
        std::ostringstream message;
        message << "OSMesaMakeCurrent refused the " << _settings.width << "x" << _settings.height << " "
                << (_settings.colorType == GL_FLOAT ? "GL_FLOAT" : "GL_UNSIGNED_BYTE") << " buffer";
        fail(message.str());
        return false;
    }
    return true;
}

bool HeadlessViewer::queryContext()
{
    _glLibrary = libraryOf("glGetString");
    const GLubyte* version = glGetString(GL_VERSION);
    if (!version)
    {
        // The link trap: a gl* symbol found before libOSMesa's (libGL's, through libglvnd with no
        // GLX context) is a no-op, and OSG would go on to render nothing or crash.
        fail("GL calls do not reach OSMesa: glGetString comes from " + _glLibrary +
             ". Link libOSMesa first and never libGL (no OpenGL::GL) in this executable.");
        return false;
    }
    _glVersion = reinterpret_cast<const char*>(version);
    const GLubyte* renderer = glGetString(GL_RENDERER);
    _glRenderer = renderer ? reinterpret_cast<const char*>(renderer) : "";
    if (std::sscanf(_glVersion.c_str(), "%d.%d", &_glMajor, &_glMinor) != 2)
    {
        fail("cannot read a version number from GL_VERSION \"" + _glVersion + "\"");
        return false;
    }
    // GL_CONTEXT_PROFILE_MASK exists from 3.2 on; older contexts are compatibility by nature.
    GLint profile = GL_CONTEXT_COMPATIBILITY_PROFILE_BIT;
    if (_glMajor > 3 || (_glMajor == 3 && _glMinor >= 2))
        glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &profile);
    _compatibilityProfile = (profile & GL_CONTEXT_COMPATIBILITY_PROFILE_BIT) != 0;
    glGetIntegerv(GL_MAX_3D_TEXTURE_SIZE, &_max3DTextureSize);
    if (!_compatibilityProfile)
    {
        fail("OSMesa returned a core-profile context (" + _glVersion + "); OSG 3.6 needs compatibility");
        return false;
    }
    OSG_NOTICE << LC << "GL " << _glVersion << ", " << _glRenderer << ", " << _settings.width << "x"
               << _settings.height << (_settings.colorType == GL_FLOAT ? " RGBA32F" : " RGBA8")
               << " buffer, GL entry points from " << _glLibrary << std::endl;
    return true;
}

void HeadlessViewer::setUpViewer()
{
    _viewer = new osgViewer::Viewer;
    // An embedded window has no context of its own: its makeCurrent and swapBuffers do nothing,
    // so OSG draws into whatever context is current, which makeCurrent() keeps ours.
    _window = _viewer->setUpViewerAsEmbeddedInWindow(0, 0, _settings.width, _settings.height);
    _viewer->setThreadingModel(osgViewer::ViewerBase::SingleThreaded);
    // Nothing here ends the viewer (no key, no window close), and no manipulator is installed,
    // so the camera's view matrix stays the caller's.
    _viewer->setKeyEventSetsDone(0);
    _viewer->setQuitEventSetsDone(false);

    // OSMesa renders into one single-buffered surface: the front buffer.
    osg::Camera* camera = _viewer->getCamera();
    camera->setDrawBuffer(GL_FRONT);
    camera->setReadBuffer(GL_FRONT);

    _viewer->realize();
    if (!_viewer->isRealized() || !_window->valid())
    {
        fail("the embedded osgViewer::Viewer did not realize");
        _viewer = nullptr;
        _window = nullptr;
        return;
    }

    // OSG calls glGetError itself once a frame (after RenderBin::draw and at the end of
    // SceneView::draw), which clears the error before checkGLErrors() can count it. Its checks
    // are switched off so that every error reaches the count, unless OSG_GL_ERROR_CHECKING asks
    // OSG to locate errors itself.
    std::string checking;
    if (osg::getEnvVar("OSG_GL_ERROR_CHECKING", checking))
    {
        OSG_NOTICE << LC << "OSG_GL_ERROR_CHECKING=" << checking
                   << ": OSG reports GL errors with their place, and those it reports are missing from "
                      "the harness's error count"
                   << std::endl;
    }
    else
    {
        _window->getState()->setCheckForGLErrors(osg::State::NEVER_CHECK_GL_ERRORS);
    }
}

void HeadlessViewer::setSceneData(osg::Node* node)
{
    if (_viewer.valid())
        _viewer->setSceneData(node);
}

double HeadlessViewer::frameAndFinish(double simulationTime)
{
    // osgViewer::Renderer precompiles a new scene's GL objects on the next draw, draining
    // glGetError before and after whatever its checking mode; without the precompile the objects
    // compile on first use in the draw, as anything added to a scene later does, and their
    // errors reach the count.
    osgViewer::ViewerBase::Cameras cameras;
    _viewer->getCameras(cameras);
    for (osg::Camera* camera : cameras)
    {
        osgViewer::Renderer* renderer = dynamic_cast<osgViewer::Renderer*>(camera->getRenderer());
        if (renderer)
            renderer->setCompileOnNextDraw(false);
    }

    typedef std::chrono::steady_clock Clock;
    const Clock::time_point start = Clock::now();
    _viewer->frame(simulationTime);
    // llvmpipe defers rasterisation to its worker threads; glFinish waits for them so the time
    // covers the GPU work and not only the command submission.
    glFinish();
    const Clock::time_point end = Clock::now();
    ++_frameNumber;
    _lastFrameMs = std::chrono::duration<double, std::milli>(end - start).count();
    return _lastFrameMs;
}

bool HeadlessViewer::renderFrame(double simulationTime)
{
    if (!valid() || !makeCurrent())
        return false;
    frameAndFinish(simulationTime);
    checkGLErrors("frame " + std::to_string(_frameNumber));
    return true;
}

FrameStats HeadlessViewer::timeFrames(unsigned int warmup, unsigned int frames)
{
    if (!valid() || !makeCurrent())
    {
        FrameStats none = summarizeFrameTimes({});
        none.warmupFrames = warmup;
        return none;
    }
    for (unsigned int i = 0; i < warmup; ++i)
        renderFrame();

    const unsigned int errorsBefore = _glErrorCount;
    std::string firstError;
    std::vector<double> times;
    times.reserve(frames);
    for (unsigned int i = 0; i < frames; ++i)
    {
        times.push_back(frameAndFinish(USE_REFERENCE_TIME));
        const std::string error = checkGLErrors("frame " + std::to_string(_frameNumber));
        if (firstError.empty())
            firstError = error;
    }

    FrameStats stats = summarizeFrameTimes(times);
    stats.warmupFrames = warmup;
    stats.glErrors = _glErrorCount - errorsBefore;
    stats.firstGLError = firstError;
    return stats;
}

namespace
{
std::atomic<unsigned int> g_processGLErrors{0};
}

std::string HeadlessViewer::checkGLErrors(const std::string& when)
{
    std::string first;
    for (unsigned int i = 0; i < kMaxErrorsPerCheck; ++i)
    {
        const GLenum error = glGetError();
        if (error == GL_NO_ERROR)
            break;
        ++_glErrorCount;
        ++g_processGLErrors;
        const std::string text = glErrorName(error) + " after " + when;
        if (first.empty())
            first = text;
        if (_firstGLError.empty())
        {
            _firstGLError = text;
            OSG_NOTICE << LC << text << std::endl;
        }
    }
    return first;
}

unsigned int HeadlessViewer::getProcessGLErrorCount()
{
    return g_processGLErrors.load();
}

void HeadlessViewer::resetGLErrors()
{
    g_processGLErrors -= _glErrorCount;
    _glErrorCount = 0;
    _firstGLError.clear();
}

osg::ref_ptr<osg::Image> HeadlessViewer::readImage(GLenum type)
{
    if (!valid() || !makeCurrent())
        return nullptr;
    // Read what the master camera drew into the window: the default framebuffer's front buffer.
    // OSG binds any FBO it needs at the start of each render stage, so resetting the read binding
    // between frames is harmless.
    osg::GLExtensions* ext = _window->getState()->get<osg::GLExtensions>();
    if (ext && ext->isFrameBufferObjectSupported)
        ext->glBindFramebuffer(GL_READ_FRAMEBUFFER_EXT, 0);
    glReadBuffer(GL_FRONT);
    // Mesa treats OSMesa's window-system buffer as fixed point for GL_CLAMP_READ_COLOR's default
    // GL_FIXED_ONLY, even when it is GL_FLOAT, and clamps the read to [0, 1] (fragment outputs
    // are stored unclamped). Reading unclamped keeps values above 1 and below 0.
    const bool unclampRead = type == GL_FLOAT && ext && ext->isClampColorSupported;
    GLint readClamp = GL_FIXED_ONLY;
    if (unclampRead)
    {
        glGetIntegerv(GL_CLAMP_READ_COLOR, &readClamp);
        ext->glClampColor(GL_CLAMP_READ_COLOR, GL_FALSE);
    }

    osg::ref_ptr<osg::Image> image = new osg::Image;
    // Packing 1: rows are tight whatever the width.
    image->readPixels(0, 0, _settings.width, _settings.height, GL_RGBA, type, 1);
    if (unclampRead)
        ext->glClampColor(GL_CLAMP_READ_COLOR, static_cast<GLenum>(readClamp));
    if (type == GL_FLOAT)
        image->setInternalTextureFormat(GL_RGBA32F_ARB);
    checkGLErrors("readback");
    return image;
}

osg::ref_ptr<osg::Image> HeadlessViewer::readRGBA8()
{
    return readImage(GL_UNSIGNED_BYTE);
}

osg::ref_ptr<osg::Image> HeadlessViewer::readFloat()
{
    return readImage(GL_FLOAT);
}

bool HeadlessViewer::writeImage(const osg::Image& image, const std::string& path, std::string* error)
{
    std::string problem;
    if (!image.data() || image.s() < 1 || image.t() < 1)
        problem = "cannot write " + path + ": the image is empty";
    else if (image.getDataType() != GL_UNSIGNED_BYTE)
        problem = "cannot write " + path + ": only 8-bit images are written (read the frame with readRGBA8)";
    else if (!osgDB::writeImageFile(image, path))
        problem = "cannot write " + path + " (no writer for its extension, or the file cannot be created)";
    if (problem.empty())
        return true;
    OSG_WARN << LC << problem << std::endl;
    if (error)
        *error = problem;
    return false;
}

bool HeadlessViewer::writePNG(const std::string& path)
{
    osg::ref_ptr<osg::Image> image = readRGBA8();
    if (!image.valid())
    {
        OSG_WARN << LC << "cannot write " << path << ": " << (_error.empty() ? "no frame" : _error)
                 << std::endl;
        return false;
    }
    return writeImage(*image, path);
}

void HeadlessViewer::close()
{
    if (!_context)
        return;
    const bool current = makeCurrent();
    if (_viewer.valid())
    {
        unsigned int contextID = 0;
        const bool hadState = _window.valid() && _window->getState();
        if (hadState)
            contextID = _window->getState()->getContextID();
        _viewer->stopThreading();
        osgViewer::ViewerBase::Contexts contexts;
        _viewer->getContexts(contexts);
        for (osg::GraphicsContext* gc : contexts)
        {
            // With our context current, close() releases the GL objects the scene holds for this
            // context and deletes them. Without it, close(false) only forgets them.
            gc->close(current);
        }
        // The cached extension table of this context ID would otherwise be reused by the next
        // context that gets the same ID, which may be a different GL version.
        if (hadState)
            osg::GLExtensions::Set(contextID, nullptr);
        _window = nullptr;
        _viewer = nullptr;
    }
    if (current)
        OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
    OSMesaDestroyContext(_context);
    _context = nullptr;
    _buffer.clear();
    _buffer.shrink_to_fit();
}

} // namespace headless
