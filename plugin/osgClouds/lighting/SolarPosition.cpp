/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The sun's position and colours: the definitions are at the top of <osgClouds/SolarPosition>.
#include <osgClouds/SolarPosition>

#include <algorithm>
#include <cmath>
#include <sstream>

namespace osgClouds
{

namespace
{
const double kDeg = M_PI / 180.0;

bool leapYear(int y)
{
    return (y % 4 == 0 && y % 100 != 0) || y % 400 == 0;
}

int daysInMonth(int y, int m)
{
    static const int days[12] = {31, 28, 31, 30, 31, 30, 31, 31, 30, 31, 30, 31};
    return m == 2 && leapYear(y) ? 29 : days[m - 1];
}
} // namespace

std::string SolarTime::validate() const
{
    std::ostringstream out;
    if (year < 1900 || year > 2200)
        out << "SolarTime: year = " << year << " is not in [1900, 2200]";
    else if (month < 1 || month > 12)
        out << "SolarTime: month = " << month << " is not in [1, 12]";
    else if (day < 1 || day > daysInMonth(year, month))
        out << "SolarTime: day = " << day << " is not a day of " << year << "-" << month;
    else if (!(localHours >= 0.0 && localHours < 24.0))
        out << "SolarTime: localHours = " << localHours << " is not in [0, 24)";
    else if (!(utcOffsetHours >= -14.0 && utcOffsetHours <= 14.0))
        out << "SolarTime: utcOffsetHours = " << utcOffsetHours << " is not in [-14, 14]";
    else if (!(latitudeDeg >= -90.0 && latitudeDeg <= 90.0))
        out << "SolarTime: latitudeDeg = " << latitudeDeg << " is not in [-90, 90]";
    else if (!(longitudeDeg >= -180.0 && longitudeDeg <= 180.0))
        out << "SolarTime: longitudeDeg = " << longitudeDeg << " is not in [-180, 180]";
    return out.str();
}

SolarPosition solarPosition(const SolarTime& t)
{
    SolarPosition s;
    if (!t.validate().empty())
    {
        s.elevationDeg = -90.0;
        s.direction = osg::Vec3d(0.0, 0.0, -1.0);
        return s;
    }
    int dayOfYear = t.day;
    for (int m = 1; m < t.month; ++m)
        dayOfYear += daysInMonth(t.year, m);
    const double daysInYear = leapYear(t.year) ? 366.0 : 365.0;
    // UTC hour of the local time; the fractional year (radians) counts UTC days.
    const double utcHours = t.localHours - t.utcOffsetHours;
    const double gamma = 2.0 * M_PI / daysInYear * (double(dayOfYear) - 1.0 + (utcHours - 12.0) / 24.0);
    const double eqtime = 229.18 * (0.000075 + 0.001868 * std::cos(gamma) - 0.032077 * std::sin(gamma) -
                                    0.014615 * std::cos(2.0 * gamma) - 0.040849 * std::sin(2.0 * gamma));
    const double decl = 0.006918 - 0.399912 * std::cos(gamma) + 0.070257 * std::sin(gamma) -
                        0.006758 * std::cos(2.0 * gamma) + 0.000907 * std::sin(2.0 * gamma) -
                        0.002697 * std::cos(3.0 * gamma) + 0.00148 * std::sin(3.0 * gamma);
    // True solar time (minutes) and the hour angle (degrees, 0 at solar noon, positive after).
    const double tst = utcHours * 60.0 + eqtime + 4.0 * t.longitudeDeg;
    const double ha = (tst / 4.0 - 180.0) * kDeg;
    const double lat = t.latitudeDeg * kDeg;
    const double cosZenith = std::max(
        -1.0, std::min(1.0, std::sin(lat) * std::sin(decl) + std::cos(lat) * std::cos(decl) * std::cos(ha)));
    const double elevation = M_PI / 2.0 - std::acos(cosZenith);
    // Direction in east-north-up from the hour angle and declination directly (no quadrant rules):
    // east = -cos(decl) sin(ha), north = sin(decl) cos(lat) - cos(decl) cos(ha) sin(lat).
    const double east = -std::cos(decl) * std::sin(ha);
    const double north = std::sin(decl) * std::cos(lat) - std::cos(decl) * std::cos(ha) * std::sin(lat);
    s.direction = osg::Vec3d(east, north, cosZenith);
    s.direction.normalize();
    s.elevationDeg = elevation / kDeg;
    s.azimuthDeg = std::atan2(east, north) / kDeg;
    if (s.azimuthDeg < 0.0)
        s.azimuthDeg += 360.0;
    s.equationOfTimeMin = eqtime;
    s.declinationDeg = decl / kDeg;
    return s;
}

void sunAndSkyColors(double elevationDeg, osg::Vec3d& sun, osg::Vec3d& sky)
{
    if (!std::isfinite(elevationDeg))
        elevationDeg = -90.0;
    // Sky light: full by 20 degrees, a fifth at the horizon, a twilight glow to -6 degrees.
    const double glow = std::min(1.0, std::max(0.0, (elevationDeg + 6.0) / 6.0));
    const double day = std::min(1.0, std::max(0.0, elevationDeg / 20.0));
    const double level = 0.02 + 0.18 * glow + 0.8 * day;
    sky = osg::Vec3d(0.78, 0.86, 1.0) * level;
    if (elevationDeg < -1.0)
    {
        sun = osg::Vec3d(0.0, 0.0, 0.0);
        return;
    }
    // Kasten-Young air mass; at and below the horizon its value at 0 degrees (about 38).
    const double h = std::max(0.0, elevationDeg);
    const double airMass = 1.0 / (std::sin(h * kDeg) + 0.50572 * std::pow(h + 6.07995, -1.6364));
    const double tau[3] = {0.043 + 0.1, 0.098 + 0.1, 0.24 + 0.1};
    for (int c = 0; c < 3; ++c)
        sun[c] = std::exp(-tau[c] * (airMass - 1.0));
    // From -1 to 0 degrees the disc sets: fade to black.
    if (elevationDeg < 0.0)
        sun *= 1.0 + elevationDeg;
}

} // namespace osgClouds
