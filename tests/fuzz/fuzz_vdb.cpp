// Fuzz target: the OpenVDB reader on any bytes as a .vdb file, at full resolution and
// downsampled. A read either gives a volume that passes checkVolume or fails with an error.
#include "FuzzSupport.h"

#include <osgClouds/VdbReader>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::string path = fuzz::writeInput(data, size, ".vdb");
    for (int downsample : {1, 3})
    {
        osgClouds::VdbOptions options;
        options.downsample = downsample;
        options.memoryBudget = 64u << 20;
        osgClouds::VdbReport report;
        std::string error;
        osg::ref_ptr<osgClouds::CloudVolume> v = osgClouds::readVdb(path, options, report, error);
        const std::string what = "readVdb downsample " + std::to_string(downsample);
        if (v)
            fuzz::checkVolume(*v, what);
        else
            fuzz::check(!error.empty(), what + " failed without an error");
    }
    return 0;
}
