// A user's program against an installed osgClouds: headers, library, plugin and shaders.
#include <osgClouds/CloudVolume>
#include <osgClouds/Optics>
#include <osgClouds/Version>

#include <osgDB/FileNameUtils>
#include <osgDB/ReadFile>
#include <osgDB/Registry>

#include <cmath>
#include <fstream>
#include <iostream>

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
    // osgDB finds plugins as osgPlugins-<version>/osgdb_<ext>.so under its library path.
    osgDB::Registry::instance()->getLibraryFilePathList().push_front(osgDB::getFilePath(CONSUMER_PLUGIN_DIR));
    osg::ref_ptr<osgDB::Options> options = new osgDB::Options("volume nx=8 ny=6 nz=4 seed=3");
    osg::ref_ptr<osgClouds::CloudVolume> volume =
        osgDB::readRefFile<osgClouds::CloudVolume>("procedural.clouds", options.get());
    if (!volume || volume->getGrid().nx != 8 || volume->getGrid().ny != 6 || volume->getGrid().nz != 4)
    {
        std::cerr << "procedural.clouds through the installed plugin failed" << std::endl;
        return 1;
    }
    std::cout << "consumer ok: " << volume->getGrid().voxelCount() << " cells" << std::endl;
    return 0;
}
