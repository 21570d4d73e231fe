// The directory of the shared object a function lives in (private to the in-tree libraries): how
// the node kit finds the plugin installed beside it, and the readers their reader process.
#ifndef OSGCLOUDS_LIBRARY_PATH_H
#define OSGCLOUDS_LIBRARY_PATH_H

#include <osgDB/FileNameUtils>
#include <osgDB/FileUtils>

#include <dlfcn.h>

#include <string>

namespace osgClouds
{

/** The real directory of the shared object (or program) holding the code at address, without a
 *  trailing separator; empty when the loader does not know it. */
inline std::string directoryOfCodeAt(void (*address)())
{
    Dl_info info;
    if (::dladdr(reinterpret_cast<void*>(address), &info) == 0 || !info.dli_fname)
        return std::string();
    return osgDB::getFilePath(osgDB::getRealPath(info.dli_fname));
}

} // namespace osgClouds

#endif
