// Holds the GLSL view pass (shaders/clouds_raycast.vert/.frag, as <osgClouds/Shaders> serves them)
// to the CPU view pass it copies (ReferenceRenderer::render): the same small procedural cloud,
// lit by computeLight, the same camera and settings, rendered by Mesa (llvmpipe) in a raw OSMesa
// context into an RGBA32F framebuffer, compared pixel by pixel.
//
// The link trap (shared/docs/DESIGN.md). This test needs the library (the volume, the lighting,
// the reference renderer, the shader sources), and the library links libosg, which links libGL.
// Every GL call here must reach OSMesa and none the libGL dispatcher (with no GLX context its
// entry points do nothing). The test therefore links libOSMesa first, before osgClouds: the
// executable's NEEDED list starts with libOSMesa, libGL only arrives later as a dependency of
// libosg, and the dynamic linker binds each gl* symbol to the first library in load order that
// defines it, libOSMesa (checked with LD_DEBUG=bindings LD_BIND_NOW=1: all of the executable's
// gl* and OSMesa* symbols bind to libOSMesa.so.8). OSG's own GL code is never run here. Were the
// binding wrong, every GL call would do nothing: RendererIsMesa would see no renderer string, and
// each parity case checks that the cloud covers part of the image.
//
// The GL headers first (support/OSMesaTestContext.h): OSG's headers include <GL/gl.h>, and the
// prototypes of GL 2+ must be declared by then.
#include "support/OSMesaTestContext.h"

#include "support/TestScenes.h"

#include <osgClouds/CloudDetail>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/reference/ReferenceRenderer>
#include <osgClouds/Shaders>

#include <osg/Matrixd>
#include <osg/Notify>
#include <osgDB/Registry>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

using namespace osgClouds;
using testscenes::compare;
using testscenes::describe;
using testscenes::Difference;
using testscenes::kMeanRadianceTol;

namespace
{
const int kWidth = 64;
const int kHeight = 48;

// The tolerances of GPU against CPU (testscenes::kMeanRadianceTol and the others) and what they
// were measured against: tests/support/TestScenes.h.

struct Scene
{
    osg::ref_ptr<CloudVolume> volume;
    osg::ref_ptr<LightVolume> light;
    ReferenceCamera camera;
    RenderSettings settings;
};

const osg::Vec3d kSun(0.5, 0.3, 0.6);

ReferenceCamera outsideCamera()
{
    return testscenes::outsideCamera(kWidth, kHeight);
}

Scene uniformScene(const LightModel& model = LightModel())
{
    Scene s;
    s.volume = testscenes::smallCloudVolume();
    LightResult r = computeLight(*s.volume, kSun, model);
    EXPECT_TRUE(r.error.empty()) << r.error;
    s.light = r.light;
    s.camera = outsideCamera();
    s.settings.steps = 64;
    s.settings.ambient = 0.1;
    return s;
}

// The procedural field moved onto non-uniform levels (thin at the bottom, 1 : 3.75 to the top),
// with a varying albedo and varying lobe weights, lit at half resolution (a 12 x 12 x 6 light grid
// on every second level: non-uniform too, and a grid of its own).
Scene nonUniformScene()
{
    osg::ref_ptr<CloudVolume> base = testscenes::smallCloudVolume();
    CloudVolume::Fields f = testscenes::fieldsOf(*base);
    f.grid = testscenes::withNonUniformLevels(f.grid, 2000.0);
    const std::size_t n = f.grid.voxelCount();
    f.albedo.resize(n);
    for (std::size_t c = 0; c < n; ++c)
    {
        f.albedo[c] = 0.8f + 0.2f * float((c * 7919u) % 101u) / 100.0f;
        f.phaseWeights[2 * c] *= 1.0f + float((c * 104729u) % 13u);
    }
    Scene s;
    s.volume = testscenes::makeVolume(f);
    EXPECT_FALSE(s.volume->getGrid().isUniformZ());
    LightModel model;
    model.downsample = 2;
    LightResult r = computeLight(*s.volume, kSun, model);
    EXPECT_TRUE(r.error.empty()) << r.error;
    s.light = r.light;
    EXPECT_EQ(s.light->getGrid().nx, 12);
    EXPECT_EQ(s.light->getGrid().nz, 6);
    EXPECT_FALSE(s.light->getGrid().isUniformZ());
    s.camera = outsideCamera();
    s.settings.steps = 64;
    return s;
}

struct Image
{
    std::vector<float> radiance, alpha; // row 0 at the top, as RenderedImage
    std::vector<float> haze;            // with CLOUDS_HAZE: green less red (u_hazeColor (0, 1, 0))
    bool finite = true;
    GLenum glError = GL_NO_ERROR;
};

// What OSG does with #pragma import_defines and StateSet::setDefine: the #define lines go right
// after the #version line (which must stay first).
std::string withDefines(const std::string& source, const std::vector<std::string>& defines)
{
    std::string lines;
    for (const std::string& d : defines)
        lines += "#define " + d + "\n";
    const std::size_t eol = source.find('\n');
    if (source.rfind("#version", 0) != 0 || eol == std::string::npos)
        return lines + source;
    return source.substr(0, eol + 1) + lines + source.substr(eol + 1);
}

GLuint compile(GLenum stage, const std::string& source, std::string& log)
{
    return osmesatest::compileShader(stage, source, log);
}

GLuint texture3D(GLenum internalFormat, GLenum format, const VolumeGrid& g, const std::vector<float>& data)
{
    GLuint tex = 0;
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_3D, tex);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MIN_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_MAG_FILTER, GL_LINEAR);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
    glTexParameteri(GL_TEXTURE_3D, GL_TEXTURE_WRAP_R, GL_CLAMP_TO_EDGE);
    glTexImage3D(GL_TEXTURE_3D, 0, GLint(internalFormat), g.nx, g.ny, g.nz, 0, format, GL_FLOAT, data.data());
    return tex;
}

// The level centres of a grid in the volume's local frame (relative to the density origin).
GLuint levelCentres(const VolumeGrid& g, double originZ)
{
    std::vector<float> centres;
    for (int k = 0; k < g.nz; ++k)
        centres.push_back(float(g.origin.z() - originZ + 0.5 * (g.zLevels[k] + g.zLevels[k + 1])));
    GLuint tex = 0;
    glGenTextures(1, &tex);
    glBindTexture(GL_TEXTURE_1D, tex);
    glTexParameteri(GL_TEXTURE_1D, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
    glTexParameteri(GL_TEXTURE_1D, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
    glTexImage1D(GL_TEXTURE_1D, 0, GL_R32F, g.nz, 0, GL_RED, GL_FLOAT, centres.data());
    return tex;
}

// Deliberate mistakes on the GPU side only, for the controls (the defaults make none).
struct GpuOptions
{
    /** Applied to the sun direction handed to the shader: -1 flips the phase angle. */
    double sunSign = 1.0;
    /** Shift of the light grid's origin, in light cells along x. */
    double lightShiftCells = 0.0;
    /** Leaves CLOUDS_NONUNIFORM_Z out (the host forgot that the levels are not uniform). */
    bool forceUniformZ = false;
    /** A textual edit of the fragment shader: the first occurrence of editFrom becomes editTo. */
    std::string editFrom, editTo;
};

class GlslRaycast : public ::testing::Test
{
protected:
    void SetUp() override
    {
        ASSERT_NO_FATAL_FAILURE(_gl.create(kWidth, kHeight));
        ASSERT_NO_FATAL_FAILURE(_gl.attachFloatTarget(kWidth, kHeight));
        ASSERT_EQ(glGetError(), GLenum(GL_NO_ERROR));
    }

    void TearDown() override { _gl.destroy(); }

    // Compiles and links the view pass with defines (and the fragment shader edited when the
    // options say so); 0, and a test failure, when it does not build.
    GLuint program(const std::vector<std::string>& defines, const GpuOptions& options = GpuOptions())
    {
        const std::string vert = shaderSource("clouds_raycast.vert");
        std::string frag = shaderSource("clouds_raycast.frag");
        EXPECT_FALSE(vert.empty());
        EXPECT_FALSE(frag.empty());
        if (!options.editFrom.empty())
        {
            const std::size_t at = frag.find(options.editFrom);
            EXPECT_NE(at, std::string::npos) << "no '" << options.editFrom << "' in the shader";
            if (at != std::string::npos)
                frag.replace(at, options.editFrom.size(), options.editTo);
        }
        std::string log;
        GLuint vs = compile(GL_VERTEX_SHADER, withDefines(vert, defines), log);
        EXPECT_NE(vs, 0u) << "clouds_raycast.vert:\n" << log;
        GLuint fs = compile(GL_FRAGMENT_SHADER, withDefines(frag, defines), log);
        EXPECT_NE(fs, 0u) << "clouds_raycast.frag:\n" << log;
        if (!vs || !fs)
            return 0;
        GLuint p = osmesatest::linkProgram({vs, fs}, log);
        EXPECT_TRUE(p != 0u) << "link failed:\n" << log;
        glDeleteShader(vs);
        glDeleteShader(fs);
        return p;
    }

    // What a CloudNode will do, by hand: textures and uniforms from the volume and the light
    // volume, the box's back faces drawn with the camera's matrices.
    Image render(const Scene& scene, const GpuOptions& options = GpuOptions())
    {
        Image image;
        const CloudVolume& volume = *scene.volume;
        const LightVolume& light = *scene.light;
        const VolumeGrid& g = volume.getGrid();
        const VolumeGrid& lg = light.getGrid();
        const RenderSettings& s = scene.settings;
        const bool scattered = light.hasScattered();
        const VolumeGrid& sg = light.getScattered().grid;
        const bool nonUniform = (!g.isUniformZ() || !lg.isUniformZ() || (scattered && !sg.isUniformZ())) &&
                                !options.forceUniformZ;
        // The medium is uploaded as RG32F with the weights in their own texture: the variant a
        // node uses for 3 or 4 lobes (test_cloudnode covers the packed one).
        std::vector<std::string> defines = {"CLOUDS_SEPARATE_WEIGHTS"};
        if (s.jitter)
            defines.push_back("CLOUDS_JITTER");
        if (s.earlyExitTransmittance > 0.0)
            defines.push_back("CLOUDS_EARLY_EXIT");
        const bool haze = s.hazeDensity > 0.0;
        if (haze)
            defines.push_back("CLOUDS_HAZE");
        const bool detail = s.detailStrength > 0.0;
        if (detail)
            defines.push_back("CLOUDS_DETAIL");
        if (nonUniform)
            defines.push_back("CLOUDS_NONUNIFORM_Z");
        if (scattered)
            defines.push_back("CLOUDS_SCATTERED");
        GLuint prog = program(defines, options);
        if (!prog)
            return image;

        // Textures: medium (sigma_t, albedo) and lobe weights on the density grid, the light on
        // its own grid; 32-bit float so that only the filtering differs from the CPU.
        const std::size_t n = g.voxelCount();
        const int lobes = volume.getLobes().count;
        std::vector<float> medium(2 * n), weights(4 * n, 0.0f);
        for (std::size_t c = 0; c < n; ++c)
        {
            medium[2 * c] = volume.getExtinction()[c];
            medium[2 * c + 1] = volume.getAlbedo()[c];
            for (int l = 0; l < lobes; ++l)
                weights[4 * c + std::size_t(l)] =
                    volume.getPhaseWeights()[c * std::size_t(lobes) + std::size_t(l)];
        }
        std::vector<GLuint> textures;
        glActiveTexture(GL_TEXTURE0);
        textures.push_back(texture3D(GL_RG32F, GL_RG, g, medium));
        glActiveTexture(GL_TEXTURE1);
        textures.push_back(texture3D(GL_RGBA32F, GL_RGBA, g, weights));
        glActiveTexture(GL_TEXTURE2);
        textures.push_back(texture3D(GL_R32F, GL_RED, lg, light.getLogRadiance()));
        if (nonUniform)
        {
            glActiveTexture(GL_TEXTURE3);
            textures.push_back(levelCentres(g, g.origin.z()));
            glActiveTexture(GL_TEXTURE4);
            textures.push_back(levelCentres(lg, g.origin.z()));
        }
        if (scattered)
        {
            glActiveTexture(GL_TEXTURE10);
            // Its two blocks one above the other, as CloudTechnique uploads them.
            VolumeGrid stacked = sg;
            stacked.nz = sg.nz * ScatteredLight::kBlocks;
            textures.push_back(texture3D(GL_RGBA32F, GL_RGBA, stacked, light.getScattered().moments));
            if (nonUniform)
            {
                glActiveTexture(GL_TEXTURE12);
                textures.push_back(levelCentres(sg, g.origin.z()));
            }
        }
        if (detail)
        {
            // The detail noise, periodic: GL_REPEAT, as CloudTechnique sets it.
            glActiveTexture(GL_TEXTURE13);
            VolumeGrid tile;
            tile.nx = tile.ny = tile.nz = DetailNoise::kSize;
            textures.push_back(texture3D(GL_R32F, GL_RED, tile, DetailNoise::instance().values()));
            for (GLenum wrap : {GL_TEXTURE_WRAP_S, GL_TEXTURE_WRAP_T, GL_TEXTURE_WRAP_R})
                glTexParameteri(GL_TEXTURE_3D, wrap, GL_REPEAT);
        }
        glActiveTexture(GL_TEXTURE0);

        // Uniforms, all in the local frame (world minus the density origin), computed in double.
        glUseProgram(prog);
        auto loc = [prog](const char* name) { return glGetUniformLocation(prog, name); };
        const osg::Vec3d o = g.origin;
        const osg::BoundingBoxd box = g.bounds();
        const osg::Vec3d eye = scene.camera.eye - o;
        osg::Vec3d sun = light.getSunDirection();
        sun.normalize();
        sun *= options.sunSign;
        glUniform3f(loc("u_eyeLocal"), float(eye.x()), float(eye.y()), float(eye.z()));
        glUniform3f(loc("u_sunDirection"), float(sun.x()), float(sun.y()), float(sun.z()));
        glUniform3f(loc("u_boxMax"), float(box.xMax() - box.xMin()), float(box.yMax() - box.yMin()),
                    float(box.zMax() - box.zMin()));
        glUniform1i(loc("u_steps"), s.steps);
        glUniform1f(loc("u_ambient"), float(s.ambient));
        glUniform1i(loc("u_medium"), 0);
        glUniform1i(loc("u_lobeWeights"), 1);
        glUniform1i(loc("u_light"), 2);
        glUniform4f(loc("u_lobeMask"), lobes > 0 ? 1.0f : 0.0f, lobes > 1 ? 1.0f : 0.0f,
                    lobes > 2 ? 1.0f : 0.0f, lobes > 3 ? 1.0f : 0.0f);
        const PhaseLobes& pl = volume.getLobes();
        glUniform4i(loc("u_lobeKind"), pl.kind[0], pl.kind[1], pl.kind[2], pl.kind[3]);
        glUniform4f(loc("u_lobeParam"), float(pl.param[0]), float(pl.param[1]), float(pl.param[2]),
                    float(pl.param[3]));
        glUniform3f(loc("u_densityCells"), float(g.nx), float(g.ny), float(g.nz));
        glUniform3f(loc("u_densityInvSpacing"), float(1.0 / g.dx), float(1.0 / g.dy),
                    float(g.nz / (g.zLevels.back() - g.zLevels.front())));
        const osg::Vec3d lo = lg.origin - o + osg::Vec3d(options.lightShiftCells * lg.dx, 0.0, 0.0);
        glUniform3f(loc("u_lightOrigin"), float(lo.x()), float(lo.y()), float(lo.z()));
        glUniform3f(loc("u_lightCells"), float(lg.nx), float(lg.ny), float(lg.nz));
        glUniform3f(loc("u_lightInvSpacing"), float(1.0 / lg.dx), float(1.0 / lg.dy),
                    float(lg.nz / (lg.zLevels.back() - lg.zLevels.front())));
        if (nonUniform)
        {
            glUniform1i(loc("u_densityZCentres"), 3);
            glUniform1i(loc("u_lightZCentres"), 4);
        }
        if (scattered)
        {
            const osg::Vec3d so = sg.origin - o;
            const glm::dvec4 spread = lobeSpreadG(pl.kind, pl.param);
            glUniform1i(loc("u_scattered"), 10);
            glUniform1i(loc("u_scatteredEvery"), s.scatteredEvery);
            glUniform1i(loc("u_scatteredZCentres"), 12);
            glUniform3f(loc("u_scatteredOrigin"), float(so.x()), float(so.y()), float(so.z()));
            glUniform3f(loc("u_scatteredCells"), float(sg.nx), float(sg.ny), float(sg.nz));
            glUniform3f(loc("u_scatteredInvSpacing"), float(1.0 / sg.dx), float(1.0 / sg.dy),
                        float(sg.nz / (sg.zLevels.back() - sg.zLevels.front())));
            glUniform4f(loc("u_lobeSpreadG"), float(spread[0]), float(spread[1]), float(spread[2]),
                        float(spread[3]));
        }
        if (s.jitter)
        {
            glUniform4f(loc("u_viewport"), 0.0f, 0.0f, float(kWidth), float(kHeight));
            glUniform1ui(loc("u_jitterSeed"), s.jitterSeed);
        }
        if (s.earlyExitTransmittance > 0.0)
            glUniform1f(loc("u_earlyExitTransmittance"), float(s.earlyExitTransmittance));
        if (detail)
        {
            glUniform1i(loc("u_detailNoise"), 13);
            glUniform1f(loc("u_detailInvScale"), float(1.0 / s.detailScale));
            glUniform1f(loc("u_detailStrength"), float(s.detailStrength));
            glUniform1f(loc("u_detailInvCore"), float(detailInverseCore(volume.getMaxExtinction())));
            glUniform1f(loc("u_detailFeature"), float(s.detailFeatureSize()));
            glUniform1f(loc("u_pixelAngle"),
                        float(2.0 * std::tan(scene.camera.fovyDeg * M_PI / 360.0) / double(kHeight)));
        }
        if (haze)
        {
            // Green alone: red is the radiance, green less red the haze weight.
            // The density at the local frame's z = 0, in double (as CloudTechnique).
            glUniform1f(loc("u_hazeDensity"), float(s.hazeDensityAt(o.z())));
            glUniform1f(loc("u_hazeInvScaleHeight"), float(s.hazeInvScaleHeight()));
            glUniform3f(loc("u_hazeColor"), 0.0f, 1.0f, 0.0f);
        }

        // The camera of ReferenceCamera: a symmetric perspective and a look-at, in the local frame.
        const ReferenceCamera& cam = scene.camera;
        const osg::Matrixd projection =
            osg::Matrixd::perspective(cam.fovyDeg, double(cam.width) / double(cam.height), 1.0, 1e5);
        const osg::Matrixd view = osg::Matrixd::lookAt(eye, cam.center - o, cam.up);
        glMatrixMode(GL_PROJECTION);
        glLoadMatrixd(projection.ptr());
        glMatrixMode(GL_MODELVIEW);
        glLoadMatrixd(view.ptr());

        glViewport(0, 0, kWidth, kHeight);
        glDisable(GL_DEPTH_TEST);
        glDisable(GL_BLEND);
        glClearColor(0.0f, 0.0f, 0.0f, 0.0f);
        glClear(GL_COLOR_BUFFER_BIT);
        glEnable(GL_CULL_FACE);
        glCullFace(GL_FRONT);
        drawBox(box.xMax() - box.xMin(), box.yMax() - box.yMin(), box.zMax() - box.zMin());

        std::vector<float> rgba(4 * kWidth * kHeight);
        glReadPixels(0, 0, kWidth, kHeight, GL_RGBA, GL_FLOAT, rgba.data());
        image.glError = glGetError();
        image.radiance.resize(std::size_t(kWidth) * kHeight);
        image.alpha.resize(image.radiance.size());
        image.haze.assign(image.radiance.size(), 0.0f);
        for (int y = 0; y < kHeight; ++y)
            for (int x = 0; x < kWidth; ++x)
            {
                // GL's row 0 is the bottom one.
                const float* px = &rgba[4 * (std::size_t(kHeight - 1 - y) * kWidth + std::size_t(x))];
                const std::size_t k = std::size_t(y) * kWidth + std::size_t(x);
                image.radiance[k] = px[0];
                image.alpha[k] = px[3];
                image.haze[k] = px[1] - px[0];
                image.finite = image.finite && std::isfinite(px[0]) && std::isfinite(px[1]) &&
                               std::isfinite(px[2]) && std::isfinite(px[3]) && (haze || px[0] == px[1]) &&
                               px[0] == px[2];
            }
        glUseProgram(0);
        glDeleteProgram(prog);
        glDeleteTextures(GLsizei(textures.size()), textures.data());
        return image;
    }

    // The box [0, size] with outward faces wound counter-clockwise seen from outside.
    static void drawBox(double sx, double sy, double sz)
    {
        auto v = [&](int i, int j, int k) { glVertex3d(i * sx, j * sy, k * sz); };
        glBegin(GL_QUADS);
        v(0, 0, 0), v(0, 0, 1), v(0, 1, 1), v(0, 1, 0); // -x
        v(1, 0, 0), v(1, 1, 0), v(1, 1, 1), v(1, 0, 1); // +x
        v(0, 0, 0), v(1, 0, 0), v(1, 0, 1), v(0, 0, 1); // -y
        v(0, 1, 0), v(0, 1, 1), v(1, 1, 1), v(1, 1, 0); // +y
        v(0, 0, 0), v(0, 1, 0), v(1, 1, 0), v(1, 0, 0); // -z
        v(0, 0, 1), v(1, 0, 1), v(1, 1, 1), v(0, 1, 1); // +z
        glEnd();
    }

    // Renders scene on both sides and holds the GPU image to the tolerances.
    Difference expectParity(const Scene& scene, const std::string& what)
    {
        RenderedImage cpu = renderReference(*scene.volume, *scene.light, scene.camera, scene.settings);
        EXPECT_TRUE(cpu.error.empty()) << cpu.error;
        Image gpu = render(scene);
        Difference d;
        if (gpu.radiance.size() != cpu.radiance.size())
        {
            ADD_FAILURE() << what << ": no GPU image";
            return d;
        }
        EXPECT_TRUE(gpu.finite) << what << ": a NaN, Inf or non-grey pixel";
        EXPECT_EQ(gpu.glError, GLenum(GL_NO_ERROR)) << what;
        d = compare(cpu, gpu);
        testscenes::expectWithinParityTolerances(d, kWidth * kHeight, what);
        return d;
    }

    osmesatest::Context _gl;
};
} // namespace

// Guards the link order: with every GL call reaching OSMesa, this is Mesa's renderer.
TEST_F(GlslRaycast, RendererIsMesa)
{
    const char* renderer = reinterpret_cast<const char*>(glGetString(GL_RENDERER));
    ASSERT_NE(renderer, nullptr) << "glGetString returned null: GL calls do not reach OSMesa (link order)";
    std::printf("[ renderer ] %s, %s\n", renderer, reinterpret_cast<const char*>(glGetString(GL_VERSION)));
    EXPECT_NE(std::string(renderer).find("llvmpipe"), std::string::npos) << renderer;
}

TEST_F(GlslRaycast, EveryVariantCompiles)
{
    for (int mask = 0; mask < 8; ++mask)
    {
        std::vector<std::string> defines = {"CLOUDS_SEPARATE_WEIGHTS"};
        if (mask & 1)
            defines.push_back("CLOUDS_JITTER");
        if (mask & 2)
            defines.push_back("CLOUDS_EARLY_EXIT");
        if (mask & 4)
            defines.push_back("CLOUDS_NONUNIFORM_Z");
        GLuint p = program(defines);
        EXPECT_NE(p, 0u) << "variant " << mask;
        glDeleteProgram(p);
    }
}

// The jitter hash of the shader equals viewJitterHash bit for bit (the offsets then too).
TEST_F(GlslRaycast, JitterHashIsBitExact)
{
    const std::string frag = "#version 330 compatibility\n" + shaderSource("clouds_hash.glsl") + R"(
uniform uint u_seed;
layout(location = 0) out vec4 result;
void main()
{
    uvec2 pixel = uvec2(gl_FragCoord.xy);
    uint h = cloudsViewJitterHash(pixel, u_seed);
    result = vec4(float(h >> 16u), float(h & 0xffffu), cloudsViewJitterOffset(pixel, u_seed), 0.0);
}
)";
    std::string log;
    GLuint fs = compile(GL_FRAGMENT_SHADER, frag, log);
    ASSERT_NE(fs, 0u) << log;
    GLuint p = glCreateProgram();
    glAttachShader(p, fs);
    glLinkProgram(p);
    glUseProgram(p);
    glMatrixMode(GL_PROJECTION);
    glLoadIdentity();
    glMatrixMode(GL_MODELVIEW);
    glLoadIdentity();
    glViewport(0, 0, kWidth, kHeight);
    glDisable(GL_CULL_FACE);
    for (std::uint32_t seed : {0u, 1u, 0x6a09e667u})
    {
        glUniform1ui(glGetUniformLocation(p, "u_seed"), seed);
        glBegin(GL_QUADS);
        glVertex2f(-1, -1), glVertex2f(1, -1), glVertex2f(1, 1), glVertex2f(-1, 1);
        glEnd();
        std::vector<float> out(4 * kWidth * kHeight);
        glReadPixels(0, 0, kWidth, kHeight, GL_RGBA, GL_FLOAT, out.data());
        ASSERT_EQ(glGetError(), GLenum(GL_NO_ERROR));
        int wrong = 0;
        for (int y = 0; y < kHeight; ++y)
            for (int x = 0; x < kWidth; ++x)
            {
                const float* px = &out[4 * (std::size_t(y) * kWidth + std::size_t(x))];
                const std::uint32_t h = (std::uint32_t(px[0]) << 16) | std::uint32_t(px[1]);
                const std::uint32_t expected = viewJitterHash(std::uint32_t(x), std::uint32_t(y), seed);
                wrong += h != expected ||
                         double(px[2]) != viewJitterOffset(std::uint32_t(x), std::uint32_t(y), seed);
            }
        EXPECT_EQ(wrong, 0) << "seed " << seed;
    }
    glDeleteProgram(p);
    glDeleteShader(fs);
}

TEST_F(GlslRaycast, MatchesTheReferenceFromOutside)
{
    Scene s = uniformScene();
    expectParity(s, "outside, uniform z, ambient 0.1, 64 steps");
}

TEST_F(GlslRaycast, MatchesTheReferenceOnNonUniformLevels)
{
    Scene s = nonUniformScene();
    expectParity(s, "outside, non-uniform z, light downsample 2, 64 steps");
}

// The scattered light (item 5c): the default preset's photons, on a grid of its own (2x coarser),
// uniform and non-uniform levels.
TEST_F(GlslRaycast, MatchesTheReferenceWithScatteredLight)
{
    LightModel model;
    model.mode = LightModel::SINGLE;
    model.photons = 1 << 14;
    model.photonDownsample = 2;
    Scene s = uniformScene(model);
    ASSERT_TRUE(s.light->hasScattered());
    EXPECT_EQ(s.light->getScattered().grid.nx, (s.volume->getGrid().nx + 1) / 2);
    // Without the term the image differs by far more than the tolerance (the term is seen).
    RenderSettings plain = s.settings;
    const RenderedImage with = renderReference(*s.volume, *s.light, s.camera, s.settings);
    osg::ref_ptr<LightVolume> bare = new LightVolume(s.light->getGrid(), s.light->getRadiance(),
                                                     s.light->getSunDirection(), s.light->getModel());
    const RenderedImage without = renderReference(*s.volume, *bare, s.camera, plain);
    double sumWith = 0.0, sumWithout = 0.0;
    for (std::size_t k = 0; k < with.radiance.size(); ++k)
    {
        sumWith += with.radiance[k];
        sumWithout += without.radiance[k];
    }
    EXPECT_GT(sumWith, 1.2 * sumWithout) << "the scattered light adds to the image";
    expectParity(s, "outside, uniform z, scattered light on a 2x coarser grid, 64 steps");
}

TEST_F(GlslRaycast, MatchesTheReferenceWithScatteredLightOnNonUniformLevels)
{
    Scene s = nonUniformScene();
    LightModel model;
    model.downsample = 2;
    model.photons = 1 << 14;
    model.photonDownsample = 3;
    LightResult r = computeLight(*s.volume, kSun, model);
    ASSERT_TRUE(r.error.empty()) << r.error;
    s.light = r.light;
    ASSERT_TRUE(s.light->hasScattered());
    EXPECT_FALSE(s.light->getScattered().grid.isUniformZ());
    s.settings.scatteredEvery = 3;
    s.settings.jitter = true;
    s.settings.jitterSeed = 5;
    expectParity(s,
                 "outside, non-uniform z, scattered light on a 3x coarser grid of its own, a fetch every 3rd "
                 "shaded step, jitter, 64 steps");
}

TEST_F(GlslRaycast, MatchesTheReferenceWithJitter)
{
    Scene s = uniformScene();
    s.settings.steps = 24;
    s.settings.jitter = true;
    s.settings.jitterSeed = 7;
    expectParity(s, "outside, jitter seed 7, 24 steps");
}

TEST_F(GlslRaycast, MatchesTheReferenceFromInsideTheBox)
{
    Scene s = nonUniformScene();
    s.camera.eye = osg::Vec3d(-600.0, -300.0, 800.0);
    s.camera.center = osg::Vec3d(800.0, 600.0, 1000.0);
    s.camera.fovyDeg = 70.0;
    s.settings.ambient = 0.05;
    s.settings.jitter = true;
    s.settings.jitterSeed = 3;
    const Difference d = expectParity(s, "inside, non-uniform z, jitter, 64 steps");
    EXPECT_EQ(d.covered, kWidth * kHeight) << "from inside the box every ray starts in it";
}

// 9. Aerial perspective: the cloud 3-6 km away at 0.3-1.5 km, behind air thinning with height
// (scale height 1.2 km; a(t) from about 0.6 to 0.3 over it); the radiance and the haze weight
// each at parity.
TEST_F(GlslRaycast, MatchesTheReferenceWithHaze)
{
    Scene s = uniformScene();
    s.settings.hazeDensity = 3e-4;
    s.settings.jitter = true;
    s.settings.jitterSeed = 11;
    RenderedImage cpu = renderReference(*s.volume, *s.light, s.camera, s.settings);
    ASSERT_TRUE(cpu.error.empty()) << cpu.error;
    expectParity(s, "outside, haze 3e-4 /m at 0 m, scale height 1.2 km, jitter, 64 steps");
    Image gpu = render(s);
    ASSERT_EQ(gpu.haze.size(), cpu.haze.size());
    RenderedImage cpuHaze = cpu;
    cpuHaze.radiance = cpu.haze;
    Image gpuHaze = gpu;
    gpuHaze.radiance = gpu.haze;
    testscenes::expectWithinParityTolerances(compare(cpuHaze, gpuHaze), kWidth * kHeight,
                                             "the haze weight of the same");
    // The haze matters here: most of the coverage is air's, and the light is a fraction of the
    // unhazed light.
    RenderSettings clear = s.settings;
    clear.hazeDensity = 0.0;
    RenderedImage unhazed = renderReference(*s.volume, *s.light, s.camera, clear);
    double hazeSum = 0.0, alphaSum = 0.0, radianceSum = 0.0, unhazedSum = 0.0;
    for (std::size_t i = 0; i < cpu.haze.size(); ++i)
    {
        hazeSum += cpu.haze[i];
        alphaSum += cpu.alpha[i];
        radianceSum += cpu.radiance[i];
        unhazedSum += unhazed.radiance[i];
    }
    EXPECT_GT(hazeSum, 0.4 * alphaSum);
    EXPECT_LT(radianceSum, 0.6 * unhazedSum);
    // Air as thick at every height hazes more.
    RenderSettings uniform = s.settings;
    uniform.hazeScaleHeight = 0.0;
    RenderedImage uniformAir = renderReference(*s.volume, *s.light, s.camera, uniform);
    double uniformHazeSum = 0.0;
    for (float h : uniformAir.haze)
        uniformHazeSum += h;
    EXPECT_GT(uniformHazeSum, 1.2 * hazeSum);
    EXPECT_GT(radianceSum, 0.1 * unhazedSum);
}

// 10. Sub-grid detail: the noise's tile 4 km (features from 250 m) over the small cloud, full
// strength, faded by the pixels' footprint (a 64 x 48 image: about 76 m a pixel at 5 km, so
// a little); a 400 m tile would be faded out entirely here, as the second part shows.
TEST_F(GlslRaycast, MatchesTheReferenceWithDetail)
{
    Scene s = uniformScene();
    s.settings.detailStrength = 1.0;
    s.settings.detailScale = 4000.0;
    s.settings.jitter = true;
    s.settings.jitterSeed = 5;
    expectParity(s, "outside, detail 1.0 over a 4 km tile, jitter, 64 steps");
    // The detail changes the image: the same without it is far beyond the tolerances.
    RenderSettings plain = s.settings;
    plain.detailStrength = 0.0;
    RenderedImage with = renderReference(*s.volume, *s.light, s.camera, s.settings);
    RenderedImage without = renderReference(*s.volume, *s.light, s.camera, plain);
    Image none;
    none.radiance = without.radiance;
    none.alpha = without.alpha;
    const Difference d = compare(with, none);
    std::printf("[ detail   ] with against without: %s\n", describe(d).c_str());
    EXPECT_GT(d.meanRadiance, 10.0 * kMeanRadianceTol);
    // Features of 25 m under pixels of 76 m: faded to nothing, the image is the coarse one.
    RenderSettings fine = s.settings;
    fine.detailScale = 400.0;
    RenderedImage faded = renderReference(*s.volume, *s.light, s.camera, fine);
    EXPECT_EQ(faded.radiance, without.radiance);
}

TEST_F(GlslRaycast, MatchesTheReferenceWithEarlyExit)
{
    Scene s = uniformScene();
    s.settings.earlyExitTransmittance = 0.05;
    s.settings.steps = 128;
    expectParity(s, "outside, early exit below T = 0.05, 128 steps");
}

// The tolerances are tight enough to see the method: each control breaks one choice of the view
// pass on the GPU side only, and the image leaves the tolerance by a wide margin.
TEST_F(GlslRaycast, TolerancesCatchAWrongMethod)
{
    struct Control
    {
        const char* what;
        GpuOptions options;
        bool jitter;
        bool nonUniform;
        bool haze = false;
    };
    GpuOptions flippedSun, unflipped, shifted, uniformZ, stepStart, hazeAtEntry;
    flippedSun.sunSign = -1.0;
    unflipped.editFrom = "pixel.y = uint(u_viewport.w) - 1u - pixel.y;";
    shifted.lightShiftCells = 0.5;
    uniformZ.forceUniformZ = true;
    stepStart.editFrom = "float offset = 0.5;";
    stepStart.editTo = "float offset = 0.0;";
    hazeAtEntry.editFrom = "u_eyeLocal.z, p.z, t)";
    hazeAtEntry.editTo = "u_eyeLocal.z, u_eyeLocal.z + dir.z * t0, t0)";
    const Control controls[] = {
        {"phase angle of the wrong sign", flippedSun, false, false},
        {"jitter rows counted from the bottom", unflipped, true, false},
        {"light grid shifted by half a light cell", shifted, false, false},
        {"non-uniform levels mapped as uniform", uniformZ, false, true},
        {"samples at the start of each step", stepStart, false, false},
        {"the haze of the ray's entry at every step", hazeAtEntry, false, false, true}};
    for (const Control& c : controls)
    {
        Scene s = c.nonUniform ? nonUniformScene() : uniformScene();
        if (c.haze)
            s.settings.hazeDensity = 2e-4;
        if (c.jitter)
        {
            s.settings.steps = 24;
            s.settings.jitter = true;
            s.settings.jitterSeed = 7;
        }
        RenderedImage cpu = renderReference(*s.volume, *s.light, s.camera, s.settings);
        Image gpu = render(s, c.options);
        ASSERT_EQ(gpu.radiance.size(), cpu.radiance.size()) << c.what;
        const Difference d = compare(cpu, gpu);
        std::printf("[ control  ] %s: %s\n", c.what, describe(d).c_str());
        EXPECT_GT(std::max(d.meanRadiance, d.meanAlpha), 10.0 * kMeanRadianceTol)
            << c.what << ": " << describe(d);
    }
}

// A missing include reaches the compiler as an #error naming it (<osgClouds/Shaders>).
TEST_F(GlslRaycast, MissingIncludeFailsTheCompileWithItsName)
{
    const std::filesystem::path dir = std::filesystem::temp_directory_path() / "osgclouds_test_glsl_raycast";
    std::filesystem::create_directories(dir);
    {
        std::ofstream out(dir / "clouds_broken.frag");
        out << "#version 330 compatibility\n#pragma include clouds_missing.glsl\nvoid main() {}\n";
    }
    osgDB::FilePathList saved = osgDB::Registry::instance()->getDataFilePathList();
    osgDB::Registry::instance()->setDataFilePathList(dir.string());
    const osg::NotifySeverity level = osg::getNotifyLevel();
    osg::setNotifyLevel(osg::FATAL); // the warning is test_shaders' business
    const std::string source = shaderSource("clouds_broken.frag");
    osg::setNotifyLevel(level);
    osgDB::Registry::instance()->setDataFilePathList(saved);
    std::filesystem::remove_all(dir);

    std::string log;
    EXPECT_EQ(compile(GL_FRAGMENT_SHADER, source, log), 0u);
    EXPECT_NE(log.find("cannot find the include 'clouds_missing.glsl'"), std::string::npos) << log;
}
