// Fuzz target: the demo's command line (demo::Options::read, then the check for leftovers), for
// the windowed and the headless build. Words are taken or refused with a UsageError.
#include "FuzzSupport.h"

#include "DemoScene.h"

#include <osg/ArgumentParser>

#include <cmath>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::vector<std::string> words = fuzz::words(data, size);
    for (bool headlessBuild : {false, true})
    {
        fuzz::CommandLine line("osgclouds", words);
        osg::ArgumentParser args(&line.argc(), line.argv());
        demo::Options options;
        try
        {
            options.read(args, headlessBuild);
            demo::rejectLeftovers(args);
        }
        catch (const demo::UsageError& e)
        {
            fuzz::check(std::string(e.what()).size() > 0, "an empty usage error");
            continue;
        }
        fuzz::check(options.width >= 16 && options.width <= 8192 && options.height >= 16 &&
                        options.height <= 8192,
                    "size out of range");
        fuzz::check(options.frames >= 1, "frames < 1");
        fuzz::check(std::isfinite(options.sunSpeed) && options.sunSpeed >= 0.0, "sun speed");
        fuzz::check(options.start.validate().empty(), "start time: " + options.start.validate());
        fuzz::check(!headlessBuild || options.headless, "headless build not headless");
    }
    return 0;
}
