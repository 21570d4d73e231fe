#include "BenchCommon.h"

#include <osgDB/FileNameUtils>
#include <osgDB/ReadFile>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <sstream>

namespace bench
{

void requireWritable(const std::string& flag, const std::string& path)
{
    std::error_code ec;
    const bool existed = std::filesystem::exists(path, ec);
    errno = 0;
    std::FILE* f = std::fopen(path.c_str(), "ab");
    if (!f)
    {
        const std::string reason = errno ? std::strerror(errno) : "cannot open it for writing";
        throw std::runtime_error(flag + ": '" + path + "' is not writable (" + reason + ")");
    }
    std::fclose(f);
    if (!existed)
        std::filesystem::remove(path, ec);
}

osg::Vec3d sunDirection(double elevationDeg, double azimuthDeg)
{
    const double e = elevationDeg * M_PI / 180.0, a = azimuthDeg * M_PI / 180.0;
    return osg::Vec3d(std::cos(e) * std::cos(a), std::cos(e) * std::sin(a), std::sin(e));
}

} // namespace bench
