#include <osgClouds/Version>

#define OSGCLOUDS_STR2(x) #x
#define OSGCLOUDS_STR(x) OSGCLOUDS_STR2(x)

extern "C"
{

    const char* osgCloudsGetVersion()
    {
        return OSGCLOUDS_STR(OSGCLOUDS_MAJOR_VERSION) "." OSGCLOUDS_STR(
            OSGCLOUDS_MINOR_VERSION) "." OSGCLOUDS_STR(OSGCLOUDS_PATCH_VERSION);
    }

    const char* osgCloudsGetLibraryName()
    {
        return "osgClouds Library";
    }
}
