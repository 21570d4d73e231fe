#include "FuzzSupport.h"

#include <osgClouds/CloudVolume>

#include <osg/Notify>

#include <algorithm>
#include <cmath>

#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <unistd.h>

namespace fuzz
{
std::string writeInput(const std::uint8_t* data, std::size_t size, const std::string& suffix)
{
    const char* dir = std::getenv("TMPDIR");
    const std::string path = std::string(dir && *dir ? dir : "/tmp") + "/osgclouds_fuzz_" +
                             std::to_string(long(getpid())) + suffix;
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), std::streamsize(size));
    out.close();
    if (!out)
        fail("cannot write the input to " + path);
    return path;
}

std::vector<std::string> words(const std::uint8_t* data, std::size_t size, std::size_t maxWords)
{
    std::vector<std::string> out;
    std::string word;
    for (std::size_t i = 0; i <= size && out.size() < maxWords; ++i)
    {
        const char c = i < size ? char(data[i]) : '\0';
        if (c == '\0' || c == '\n' || c == '\t' || c == ' ')
        {
            if (!word.empty())
                out.push_back(word);
            word.clear();
        }
        else
            word.push_back(c);
    }
    return out;
}

CommandLine::CommandLine(const std::string& program, const std::vector<std::string>& words)
{
    _storage.push_back(program);
    _storage.insert(_storage.end(), words.begin(), words.end());
    for (std::string& s : _storage)
        _argv.push_back(&s[0]);
    _argv.push_back(nullptr);
    _argc = int(_storage.size());
}

void checkVolume(const osgClouds::CloudVolume& volume, const std::string& what)
{
    const osgClouds::VolumeGrid& g = volume.getGrid();
    const std::string gridError = g.validate();
    check(gridError.empty(), what + ": grid: " + gridError);
    const std::string lobeError = volume.getLobes().validate();
    check(lobeError.empty(), what + ": lobes: " + lobeError);
    const std::size_t cells = g.voxelCount();
    check(cells > 0, what + ": no cells");
    check(volume.getExtinction().size() == cells, what + ": extinction size");
    check(volume.getAlbedo().size() == cells, what + ": albedo size");
    check(volume.getPhaseWeights().size() == cells * std::size_t(volume.getLobes().count),
          what + ": phase weight size");
    float largest = 0.0f;
    for (float s : volume.getExtinction())
    {
        check(std::isfinite(s) && s >= 0.0f, what + ": extinction " + std::to_string(s));
        largest = std::max(largest, s);
    }
    check(largest == volume.getMaxExtinction(), what + ": maximum extinction");
    for (float a : volume.getAlbedo())
        check(std::isfinite(a) && a >= 0.0f && a <= 1.0f, what + ": albedo " + std::to_string(a));
    for (float w : volume.getPhaseWeights())
        check(std::isfinite(w) && w >= 0.0f, what + ": phase weight " + std::to_string(w));
}

void quietOsg()
{
    static const bool once = []
    {
        osg::setNotifyLevel(osg::FATAL);
        return true;
    }();
    (void)once;
}

void fail(const std::string& what)
{
    std::fprintf(stderr, "osgClouds fuzz check failed: %s\n", what.c_str());
    std::fflush(stderr);
    std::abort();
}
} // namespace fuzz
