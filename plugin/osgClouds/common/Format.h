// A number for an error message (private to the in-tree libraries): the shortest decimal that
// reads back as the same value, so that a message never shows two different values as the same
// number ("10 <= 10"); "nan", "inf" and "-inf" as such; the classic locale whatever the host's.
#ifndef OSGCLOUDS_FORMAT_H
#define OSGCLOUDS_FORMAT_H

#include <cmath>
#include <limits>
#include <locale>
#include <sstream>
#include <string>

namespace osgClouds
{

template <class T> std::string formatNumber(T v)
{
    if (std::isnan(v))
        return "nan";
    if (std::isinf(v))
        return v > 0 ? "inf" : "-inf";
    std::string text;
    for (int precision = 6; precision <= std::numeric_limits<T>::max_digits10; ++precision)
    {
        std::ostringstream out;
        out.imbue(std::locale::classic());
        out.precision(precision);
        out << v;
        text = out.str();
        std::istringstream in(text);
        in.imbue(std::locale::classic());
        T back = 0;
        in >> back;
        if (back == v)
            break;
    }
    return text;
}

} // namespace osgClouds

#endif
