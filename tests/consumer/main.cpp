// A user's program against an installed osgClouds: headers, library, plugin and shaders; then the
// README's first example drawn headless: procedural.clouds through osgDB with only the sun set,
// whose clouds must be lit as the "default" preset lights them.
#include <osgClouds/CloudEffects>
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolume>
#include <osgClouds/LightingEngine>
#include <osgClouds/Optics>
#include <osgClouds/Version>

#include <GL/osmesa.h>

#include <osg/Image>
#include <osgDB/FileNameUtils>
#include <osgDB/ReadFile>
#include <osgDB/WriteFile>
#include <osgDB/Registry>
#include <osgViewer/Viewer>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <vector>

namespace
{
const int kWidth = 240, kHeight = 160;

/** The display luminance (Rec. 709 weights of the 8-bit values) of each pixel of a frame of node,
 *  once its first light is drawn; empty when no light came within 60 s. */
std::vector<double> render(osgClouds::CloudNode* node, const std::string& png)
{
    std::vector<unsigned char> buffer(std::size_t(kWidth) * kHeight * 4);
    const int attribs[] = {OSMESA_FORMAT,
                           OSMESA_RGBA,
                           OSMESA_DEPTH_BITS,
                           24,
                           OSMESA_STENCIL_BITS,
                           8,
                           OSMESA_PROFILE,
                           OSMESA_COMPAT_PROFILE,
                           OSMESA_CONTEXT_MAJOR_VERSION,
                           3,
                           OSMESA_CONTEXT_MINOR_VERSION,
                           3,
                           0};
    OSMesaContext context = OSMesaCreateContextAttribs(attribs, nullptr);
    if (!context || !OSMesaMakeCurrent(context, buffer.data(), GL_UNSIGNED_BYTE, kWidth, kHeight))
    {
        std::cerr << "no OSMesa context" << std::endl;
        return {};
    }
    std::vector<double> luminance;
    {
        osgViewer::Viewer viewer;
        viewer.setUpViewerAsEmbeddedInWindow(0, 0, kWidth, kHeight);
        viewer.setThreadingModel(osgViewer::ViewerBase::SingleThreaded);
        osg::Camera* camera = viewer.getCamera();
        camera->setDrawBuffer(GL_FRONT);
        camera->setReadBuffer(GL_FRONT);
        camera->setClearColor(osg::Vec4(0.0f, 0.0f, 0.0f, 1.0f));
        camera->setProjectionMatrixAsPerspective(45.0, double(kWidth) / kHeight, 500.0, 1e6);
        camera->setComputeNearFarMode(osg::CullSettings::DO_NOT_COMPUTE_NEAR_FAR);
        // From above the deck, looking across it.
        camera->setViewMatrixAsLookAt(osg::Vec3d(0.0, -60e3, 25e3), osg::Vec3d(0.0, 0.0, 3e3),
                                      osg::Vec3d(0, 0, 1));
        viewer.setSceneData(node);
        viewer.realize();
        const auto start = std::chrono::steady_clock::now();
        int afterLight = 0;
        while (afterLight < 3 && std::chrono::steady_clock::now() - start < std::chrono::seconds(60))
        {
            viewer.frame();
            if (node->getUploadedGeneration() > 0)
                ++afterLight;
            else
                node->getLightingEngine()->waitIdle(1000.0);
        }
        if (afterLight == 3)
        {
            glFinish();
            osg::ref_ptr<osg::Image> image = new osg::Image;
            image->readPixels(0, 0, kWidth, kHeight, GL_RGBA, GL_UNSIGNED_BYTE, 1);
            osgDB::writeImageFile(*image, png); // to look at
            for (int y = 0; y < kHeight; ++y)
                for (int x = 0; x < kWidth; ++x)
                {
                    const unsigned char* p = image->data(x, y);
                    luminance.push_back((0.2126 * p[0] + 0.7152 * p[1] + 0.0722 * p[2]) / 255.0);
                }
        }
        viewer.setSceneData(nullptr);
    }
    OSMesaMakeCurrent(nullptr, nullptr, 0, 0, 0);
    OSMesaDestroyContext(context);
    return luminance;
}
} // namespace

int main()
{
    std::cout << osgCloudsGetLibraryName() << " " << osgCloudsGetVersion() << std::endl;
    double p = osgClouds::optics::phaseSchlick(0.5, 1.0);
    if (std::fabs(p - 0.75 / (4.0 * M_PI * 0.25)) > 1e-12)
    {
        std::cerr << "phaseSchlick(0.5, 1) = " << p << std::endl;
        return 1;
    }
    std::ifstream shader(std::string(CONSUMER_SHADER_DIR) + "/clouds_optics.glsl");
    if (!shader)
    {
        std::cerr << "installed shader missing in " << CONSUMER_SHADER_DIR << std::endl;
        return 1;
    }
    // The plugin is found beside the installed library, with no OSG_LIBRARY_PATH (run.cmake
    // unsets it): nothing is added to osgDB's path here.
    osg::ref_ptr<osgDB::Options> options = new osgDB::Options("volume nx=8 ny=6 nz=4 seed=3");
    osg::ref_ptr<osgClouds::CloudVolume> volume =
        osgDB::readRefFile<osgClouds::CloudVolume>("procedural.clouds", options.get());
    if (!volume || volume->getGrid().nx != 8 || volume->getGrid().ny != 6 || volume->getGrid().nz != 4)
    {
        std::cerr << "procedural.clouds through the installed plugin failed" << std::endl;
        return 1;
    }
    std::cout << "consumer ok: " << volume->getGrid().voxelCount() << " cells" << std::endl;

    // The README's example: the node as the plugin gives it, only the sun set.
    const osg::Vec3d sun(0.3, 0.4, 0.87);
    osg::ref_ptr<osgDB::Options> fieldOptions =
        new osgDB::Options("nx=80 ny=80 nz=20 sizeX=80000 sizeY=80000");
    osg::ref_ptr<osgClouds::CloudNode> plugin = dynamic_cast<osgClouds::CloudNode*>(
        osgDB::readRefNodeFile("procedural.clouds", fieldOptions.get()).get());
    if (!plugin || !plugin->getVolume())
    {
        std::cerr << "procedural.clouds as a node failed" << std::endl;
        return 1;
    }
    plugin->setSunDirection(sun);
    // The same volume in the "default" preset set by hand, and in a bare node's settings.
    osg::ref_ptr<osgClouds::CloudNode> preset = new osgClouds::CloudNode;
    preset->setVolume(plugin->getVolume());
    osgClouds::CloudMode mode;
    osgClouds::CloudMode::preset("default", mode);
    preset->setMode(mode);
    preset->setSunDirection(sun);
    osg::ref_ptr<osgClouds::CloudNode> bare = new osgClouds::CloudNode;
    bare->setVolume(plugin->getVolume());
    bare->setSunDirection(sun);

    const std::vector<double> a = render(plugin.get(), "consumer_plugin.png"),
                              b = render(preset.get(), "consumer_preset.png"),
                              c = render(bare.get(), "consumer_bare.png");
    if (a.empty() || b.empty() || c.empty())
    {
        std::cerr << "a node was not lit within 60 s" << std::endl;
        return 1;
    }
    // The cloud pixels: drawn over the black sky in any of the three frames.
    double sa = 0.0, sb = 0.0, sc = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < a.size(); ++i)
        if (a[i] > 2.0 / 255.0 || b[i] > 2.0 / 255.0 || c[i] > 2.0 / 255.0)
        {
            sa += a[i];
            sb += b[i];
            sc += c[i];
            ++n;
        }
    if (n < a.size() / 20)
    {
        std::cerr << "only " << n << " cloud pixels of " << a.size() << std::endl;
        return 1;
    }
    const double la = sa / double(n), lb = sb / double(n), lc = sc / double(n);
    std::printf(
        "consumer luminance: plugin %.4f, default preset %.4f, bare node %.4f, over %zu cloud pixels\n", la,
        lb, lc, n);
    if (std::fabs(la - lb) > 0.05 * lb)
    {
        std::cerr << "the plugin's node is not lit as the default preset: " << la << " against " << lb
                  << std::endl;
        return 1;
    }
    // The check tells the two apart: a bare node's settings draw far darker clouds.
    if (!(lc < 0.5 * lb))
    {
        std::cerr << "a bare node's clouds (" << lc << ") are not told from the preset's (" << lb << ")"
                  << std::endl;
        return 1;
    }
    std::cout << "consumer lit ok" << std::endl;
    return 0;
}
