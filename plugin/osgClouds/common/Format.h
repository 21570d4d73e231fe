// A number for an error message: up to 10 significant digits (private to the library).
#ifndef OSGCLOUDS_FORMAT_H
#define OSGCLOUDS_FORMAT_H

#include <sstream>
#include <string>

namespace osgClouds
{

inline std::string formatValue(double v)
{
    std::ostringstream s;
    s.precision(10);
    s << v;
    return s.str();
}

} // namespace osgClouds

#endif
