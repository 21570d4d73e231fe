// Fuzz target: the WRF reader (readWrf and readWrfSequence) on any bytes as a netCDF file. A read
// either gives a volume that passes checkVolume or fails with an error that says something.
#include "FuzzSupport.h"

#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/WrfReader>

#include <cmath>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::string path = fuzz::writeInput(data, size, ".nc");
    osgClouds::WrfOptions options;
    // Small, so that a header declaring a huge grid is refused rather than read.
    options.memoryBudget = 64u << 20;
    {
        osgClouds::WrfReport report;
        std::string error;
        osg::ref_ptr<osgClouds::CloudVolume> v = osgClouds::readWrf(path, options, report, error);
        if (v)
        {
            fuzz::checkVolume(*v, "readWrf");
            fuzz::check(std::isfinite(report.columnDepthModel) && std::isfinite(report.columnDepthVolume),
                        "readWrf: column depths not finite");
        }
        else
            fuzz::check(!error.empty(), "readWrf failed without an error");
    }
    {
        osgClouds::WrfReport report;
        std::string error;
        osg::ref_ptr<osgClouds::CloudVolumeSequence> s =
            osgClouds::readWrfSequence(path, options, report, error);
        if (s)
        {
            fuzz::check(s->getNumSteps() >= 1, "readWrfSequence: no steps");
            for (unsigned i = 0; i < s->getNumSteps(); ++i)
            {
                fuzz::checkVolume(*s->getStep(i), "readWrfSequence step " + std::to_string(i));
                fuzz::check(std::isfinite(s->getTime(i)) && (i == 0 || s->getTime(i) > s->getTime(i - 1)),
                            "readWrfSequence: times not increasing");
            }
        }
        else
            fuzz::check(!error.empty(), "readWrfSequence failed without an error");
    }
    return 0;
}
