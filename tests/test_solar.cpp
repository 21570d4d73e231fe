// The solar position (NOAA's general equations) against facts of the sun's motion, and the sun
// and sky colours.
#include <osgClouds/SolarPosition>

#include <gtest/gtest.h>

#include <cmath>

using namespace osgClouds;

namespace
{
SolarTime at(int y, int m, int d, double hours, double utcOffset, double lat, double lon)
{
    SolarTime t;
    t.year = y;
    t.month = m;
    t.day = d;
    t.localHours = hours;
    t.utcOffsetHours = utcOffset;
    t.latitudeDeg = lat;
    t.longitudeDeg = lon;
    return t;
}

// The local time of the highest sun of the day (solar noon), by golden-section search.
double solarNoon(SolarTime t)
{
    double a = 9.0, b = 15.0;
    for (int i = 0; i < 80; ++i)
    {
        const double c = b - (b - a) * 0.618, d = a + (b - a) * 0.618;
        t.localHours = c;
        const double ec = solarPosition(t).elevationDeg;
        t.localHours = d;
        const double ed = solarPosition(t).elevationDeg;
        (ec > ed ? b : a) = ec > ed ? d : c;
    }
    return 0.5 * (a + b);
}

// The local time the sun's elevation crosses 0 between a and b (bisection).
double crossing(SolarTime t, double a, double b)
{
    t.localHours = a;
    const bool upAtA = solarPosition(t).elevationDeg > 0.0;
    for (int i = 0; i < 60; ++i)
    {
        const double m = 0.5 * (a + b);
        t.localHours = m;
        ((solarPosition(t).elevationDeg > 0.0) == upAtA ? a : b) = m;
    }
    return 0.5 * (a + b);
}
} // namespace

TEST(SolarPosition, DeclinationAndEquationOfTimeAsTheSunMoves)
{
    // Solstices: the declination near +-23.44 degrees; equinoxes near 0.
    EXPECT_NEAR(solarPosition(at(2026, 6, 21, 12, 0, 0, 0)).declinationDeg, 23.44, 0.25);
    EXPECT_NEAR(solarPosition(at(2026, 12, 21, 12, 0, 0, 0)).declinationDeg, -23.44, 0.25);
    EXPECT_NEAR(solarPosition(at(2026, 3, 20, 12, 0, 0, 0)).declinationDeg, 0.0, 0.6);
    EXPECT_NEAR(solarPosition(at(2026, 9, 23, 12, 0, 0, 0)).declinationDeg, 0.0, 0.6);
    // The equation of time's extremes: about +16.4 min early in November, -14.2 min mid-February.
    EXPECT_NEAR(solarPosition(at(2026, 11, 3, 12, 0, 0, 0)).equationOfTimeMin, 16.4, 0.6);
    EXPECT_NEAR(solarPosition(at(2026, 2, 11, 12, 0, 0, 0)).equationOfTimeMin, -14.2, 0.6);
}

TEST(SolarPosition, NoonElevationAzimuthAndDayLength)
{
    // Nanjing (32.06 N, 118.80 E, UTC+8) at the June solstice: the noon sun at 90 - 32.06 + 23.44
    // degrees, due south; solar noon about 12:00 - 4 min * (118.80 - 120) - EoT (-1.6 min) local.
    SolarTime nanjing = at(2026, 6, 21, 12, 8, 32.06, 118.80);
    const double noon = solarNoon(nanjing);
    EXPECT_NEAR(noon, 12.0 + (4.8 + 1.6) / 60.0, 3.0 / 60.0);
    nanjing.localHours = noon;
    const SolarPosition top = solarPosition(nanjing);
    EXPECT_NEAR(top.elevationDeg, 90.0 - 32.06 + 23.44, 0.3);
    EXPECT_NEAR(top.azimuthDeg, 180.0, 2.0);
    // Morning in the east, afternoon in the west; the direction is a unit vector agreeing with
    // elevation and azimuth.
    nanjing.localHours = 9.0;
    const SolarPosition morning = solarPosition(nanjing);
    EXPECT_GT(morning.direction.x(), 0.0);
    EXPECT_NEAR(morning.direction.length(), 1.0, 1e-12);
    EXPECT_NEAR(std::asin(morning.direction.z()) * 180.0 / M_PI, morning.elevationDeg, 1e-9);
    EXPECT_NEAR(std::atan2(morning.direction.x(), morning.direction.y()) * 180.0 / M_PI, morning.azimuthDeg,
                1e-9);
    nanjing.localHours = 15.0;
    EXPECT_LT(solarPosition(nanjing).direction.x(), 0.0);
    // Sunrise and sunset symmetric about solar noon; at the equator at an equinox the geometric
    // day is 12 hours.
    nanjing.localHours = noon;
    const double rise = crossing(nanjing, 3.0, noon), set = crossing(nanjing, noon, 23.0);
    EXPECT_NEAR(0.5 * (rise + set), noon, 2.0 / 60.0);
    EXPECT_NEAR(set - rise, 14.1, 0.1) << "Nanjing: cos H = -tan(32.06) tan(23.44), 2H = 14.1 h";
    const SolarTime equator = at(2026, 3, 20, 12, 0, 0.0, 0.0);
    EXPECT_NEAR(crossing(equator, 12.1, 23.9) - crossing(equator, 0.1, 12.1), 12.0, 0.1);
    // "Nanjing, 14:00 local" in December: afternoon, south-west, about 28 degrees high.
    const SolarPosition winter = solarPosition(at(2026, 12, 14, 14.0, 8, 32.06, 118.80));
    EXPECT_NEAR(winter.elevationDeg, 27.7, 1.0);
    EXPECT_GT(winter.azimuthDeg, 180.0);
    EXPECT_LT(winter.azimuthDeg, 240.0);
    // Midnight: below the horizon.
    EXPECT_LT(solarPosition(at(2026, 6, 21, 0.0, 8, 32.06, 118.80)).elevationDeg, -20.0);
}

TEST(SolarPosition, ColoursRedAtTheHorizonAndBlackAtNight)
{
    osg::Vec3d sun, sky;
    sunAndSkyColors(60.0, sun, sky);
    for (int c = 0; c < 3; ++c)
        EXPECT_GT(sun[c], 0.85) << c;
    const osg::Vec3d noonSky = sky;
    sunAndSkyColors(3.0, sun, sky);
    EXPECT_GT(sun.x(), sun.y());
    EXPECT_GT(sun.y(), sun.z());
    EXPECT_LT(sun.z(), 0.3) << "a low sun loses its blue";
    EXPECT_LT(sky.length(), noonSky.length());
    sunAndSkyColors(-3.0, sun, sky);
    EXPECT_EQ(sun, osg::Vec3d(0.0, 0.0, 0.0));
    EXPECT_GT(sky.length(), 0.0) << "twilight";
    sunAndSkyColors(std::nan(""), sun, sky);
    EXPECT_EQ(sun, osg::Vec3d(0.0, 0.0, 0.0));
}

TEST(SolarPosition, BadTimesAreRefusedNamingTheField)
{
    for (const auto& bad : {std::make_pair(at(2026, 2, 30, 12, 0, 0, 0), "day"),
                            std::make_pair(at(2026, 13, 1, 12, 0, 0, 0), "month"),
                            std::make_pair(at(2026, 1, 1, 24.0, 0, 0, 0), "localHours"),
                            std::make_pair(at(2026, 1, 1, 12, 15, 0, 0), "utcOffsetHours"),
                            std::make_pair(at(2026, 1, 1, 12, 0, 91, 0), "latitudeDeg"),
                            std::make_pair(at(2026, 1, 1, 12, 0, 0, std::nan("")), "longitudeDeg")})
    {
        const std::string error = bad.first.validate();
        EXPECT_NE(error.find(bad.second), std::string::npos) << bad.second << ": " << error;
        EXPECT_EQ(solarPosition(bad.first).elevationDeg, -90.0);
    }
    EXPECT_TRUE(at(2028, 2, 29, 12, 0, 0, 0).validate().empty()) << "a leap day";
}
