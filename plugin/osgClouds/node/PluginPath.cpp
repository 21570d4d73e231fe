/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The osgdb_clouds plugin installed beside the library is found without OSG_LIBRARY_PATH: osgDB
// looks for "osgPlugins-<version>/osgdb_clouds.so" under each directory of its library path, and
// an osgClouds installed to its own prefix (not OSG's) puts the plugin under its own lib/. When
// the library is loaded, the directory holding it is added at the end of that list (after
// OSG_LIBRARY_PATH and OSG's own directories, which keep their precedence), if the plugin is
// there.
#include "common/LibraryPath.h"

#include <osg/Notify>
#include <osgDB/FileNameUtils>
#include <osgDB/FileUtils>
#include <osgDB/Registry>

#include <algorithm>
#include <string>

namespace
{
struct AddInstalledPluginDirectory
{
    AddInstalledPluginDirectory()
    {
        const std::string libDir = osgClouds::directoryOfCodeAt(&anchor);
        if (libDir.empty())
            return;
        const std::string plugin = libDir + "/" + OSGCLOUDS_PLUGIN_DIR_FROM_LIB + "/osgdb_clouds.so";
        if (!osgDB::fileExists(plugin))
            return;
        osgDB::FilePathList& paths = osgDB::Registry::instance()->getLibraryFilePathList();
        if (std::find(paths.begin(), paths.end(), libDir) == paths.end())
        {
            paths.push_back(libDir);
            OSG_INFO << "[osgClouds] plugin directory " << libDir << " added to osgDB's library path"
                     << std::endl;
        }
    }
    static void anchor() {}
} addInstalledPluginDirectory;
} // namespace
