/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// Where a WRF grid lies on the Earth: WrfPlacement.h (the definitions are at the top of
// <osgClouds/WrfReader>).
#include "WrfPlacement.h"
#include "WrfNetcdf.h"

#include "common/Format.h"

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <sstream>

#define LC "[osgClouds::WrfReader] "

namespace osgClouds
{
namespace wrf
{

namespace
{
// ---------------------------------------------------------------------------------------------
// Placement on the Earth (the definitions are at the top of <osgClouds/WrfReader>).

const double kPi = 3.14159265358979323846;
const double kRadPerDeg = kPi / 180.0;
// The sphere WRF's coordinates are on.
const double kEarthRadius = 6370000.0;
// Beyond these a map factor is not one (WRF domains keep them within about 0.7..1.5).
const double kMinMapFactor = 0.1, kMaxMapFactor = 10.0;
// A domain whose points move between steps by more than this share of a cell is a moving nest.
const double kMovingNestCells = 0.1;

const char* projectionName(int code)
{
    switch (code)
    {
    case 0:
        return "ideal (no projection)";
    case 1:
        return "Lambert conformal";
    case 2:
        return "polar stereographic";
    case 3:
        return "Mercator";
    case 6:
        return "latitude-longitude";
    default:
        return "unknown";
    }
}

// A point on the unit sphere.
osg::Vec3d unitVector(double latDeg, double lonDeg)
{
    const double phi = latDeg * kRadPerDeg, lambda = lonDeg * kRadPerDeg;
    return osg::Vec3d(std::cos(phi) * std::cos(lambda), std::cos(phi) * std::sin(lambda), std::sin(phi));
}

// Great-circle distance on WRF's sphere, metres (the haversine form, sound at short range).
double greatCircle(double lat1, double lon1, double lat2, double lon2)
{
    const double dphi = (lat2 - lat1) * kRadPerDeg, dlambda = (lon2 - lon1) * kRadPerDeg;
    const double a = std::sin(0.5 * dphi) * std::sin(0.5 * dphi) +
                     std::cos(lat1 * kRadPerDeg) * std::cos(lat2 * kRadPerDeg) * std::sin(0.5 * dlambda) *
                         std::sin(0.5 * dlambda);
    return 2.0 * kEarthRadius * std::asin(std::min(1.0, std::sqrt(a)));
}

// The projection's attributes, and its map factor from its formulas on the sphere (Snyder, Map
// Projections - A Working Manual, USGS Professional Paper 1395, 1987).
struct Projection
{
    int code = -1;
    double truelat1 = 0.0, truelat2 = 0.0, standLon = 0.0;
    double poleLat = 90.0, poleLon = 0.0;
    // Lambert conformal: the cone constant n.
    double cone = 0.0;

    /** A rotated latitude-longitude grid (its pole not the Earth's): its formulas need the rotated
     *  coordinates, so its spacing without map factors comes from XLAT/XLONG. */
    bool rotatedPole() const { return code == 6 && std::fabs(poleLat - 90.0) > 1e-6; }

    std::string setUp()
    {
        if (code == 1)
        {
            const double p1 = truelat1 * kRadPerDeg, p2 = truelat2 * kRadPerDeg;
            if (truelat1 * truelat2 <= 0.0 || std::fabs(truelat1) >= 90.0 || std::fabs(truelat2) >= 90.0)
                return "Lambert conformal needs TRUELAT1 and TRUELAT2 on one side of the equator, off the "
                       "equator and the poles; they are " +
                       formatNumber(truelat1) + " and " + formatNumber(truelat2);
            // Snyder eq. 15-3; n = sin(phi1) for one standard parallel.
            if (std::fabs(truelat1 - truelat2) < 1e-6)
                cone = std::sin(p1);
            else
                cone = std::log(std::cos(p1) / std::cos(p2)) /
                       std::log(std::tan(0.25 * kPi + 0.5 * p2) / std::tan(0.25 * kPi + 0.5 * p1));
        }
        else if (code == 2)
        {
            if (truelat1 == 0.0 || std::fabs(truelat1) > 90.0)
                return "polar stereographic needs TRUELAT1 in [-90, 0) or (0, 90] (its hemisphere), it is " +
                       formatNumber(truelat1);
        }
        else if (code == 3)
        {
            if (!(std::fabs(truelat1) < 90.0))
                return "Mercator needs TRUELAT1 in (-90, 90), it is " + formatNumber(truelat1);
        }
        return std::string();
    }

    /** The map factor at latitude latDeg: along the grid's x axis, or its y axis (they differ only
     *  on the latitude-longitude grid, which is not conformal). */
    double mapFactor(double latDeg, bool yAxis) const
    {
        const double phi = latDeg * kRadPerDeg, p1 = truelat1 * kRadPerDeg;
        switch (code)
        {
        case 1: // Snyder eq. 15-4
            return std::cos(p1) * std::pow(std::tan(0.25 * kPi + 0.5 * p1), cone) /
                   (std::cos(phi) * std::pow(std::tan(0.25 * kPi + 0.5 * phi), cone));
        case 2: // Snyder eq. 21-4 at the pole (phi1 = +-90), k0 making the scale true at TRUELAT1
            return truelat1 > 0.0 ? (1.0 + std::sin(p1)) / (1.0 + std::sin(phi))
                                  : (1.0 - std::sin(p1)) / (1.0 - std::sin(phi));
        case 3: // Snyder eq. 7-3, true at TRUELAT1: k = cos(phi1) / cos(phi)
            return std::cos(p1) / std::cos(phi);
        case 6: // Snyder ch. 12 (eqs. 12-1, 12-2) with DX at the equator: h = 1, k = 1 / cos(phi)
            return yAxis ? 1.0 : 1.0 / std::cos(phi);
        default:
            return 1.0;
        }
    }

    /** The angle from local east to the grid's x axis at longitude lonDeg, degrees: minus the
     *  convergence of the meridians, Snyder eq. 14-4 (theta = n (lambda - lambda0)), n = 1 at the
     *  north pole's stereographic, -1 at the south's. */
    double rotation(double lonDeg) const
    {
        double d = std::fmod(lonDeg - standLon, 360.0);
        if (d > 180.0)
            d -= 360.0;
        if (d < -180.0)
            d += 360.0;
        if (code == 1)
            return -cone * d;
        if (code == 2)
            return truelat1 > 0.0 ? -d : d;
        return 0.0;
    }
};

// Where the grid lies: its true spacing and its geo-reference, and XLAT/XLONG of the step placed.

bool globalDouble(int nc, const char* name, double& value)
{
    return nc_get_att_double(nc, NC_GLOBAL, name, &value) == NC_NOERR && std::isfinite(value);
}

// True when variable name has a leading Time dimension.
bool hasTimeDimension(int nc, const char* name)
{
    int var = -1, ndims = 0, ids[NC_MAX_VAR_DIMS];
    char dimName[NC_MAX_NAME + 1];
    if (nc_inq_varid(nc, name, &var) != NC_NOERR || nc_inq_varndims(nc, var, &ndims) != NC_NOERR ||
        ndims < 1 || nc_inq_vardimid(nc, var, ids) != NC_NOERR ||
        nc_inq_dimname(nc, ids[0], dimName) != NC_NOERR)
        return false;
    return std::string(dimName) == "Time";
}

void warn(WrfReport& report, const std::string& what)
{
    report.warnings.push_back(what);
    OSG_WARN << LC << report.file << ": " << what << std::endl;
}

// Reads XLAT/XLONG at step t into lat, lon (both, or present = false); checks their values.
bool readLatLon(Reader& r, std::size_t t, std::size_t ny, std::size_t nx, std::vector<float>& lat,
                std::vector<float>& lon, bool& present)
{
    const std::vector<std::string> plane = {"south_north", "west_east"};
    bool hasLat = false, hasLon = false;
    if (!r.field("XLAT", t, plane, lat, false, &hasLat) || !r.field("XLONG", t, plane, lon, false, &hasLon))
        return false;
    present = hasLat && hasLon;
    if (!present)
        return true;
    for (std::size_t c = 0; c < ny * nx; ++c)
        if (!(std::fabs(lat[c]) <= 90.0f) || !(std::fabs(lon[c]) <= 360.0f))
            return r.fail("XLAT, XLONG = " + formatNumber(lat[c]) + ", " + formatNumber(lon[c]) +
                          " at column " + std::to_string(c % nx) + ", row " + std::to_string(c / nx) +
                          " is not a latitude and longitude");
    return true;
}
} // namespace

// Places the grid of step t (the definitions are at the top of <osgClouds/WrfReader>).
bool placeGrid(const std::string& path, int nc, std::size_t t, std::size_t ny, std::size_t nx, double DX,
               double DY, Placement& out, WrfReport& report, std::string& error)
{
    Reader r{path, nc, std::string()};
    GeoReference& geo = out.geo;
    geo = GeoReference();
    geo.gridDx = DX;
    geo.gridDy = DY;
    geo.earthRadius = kEarthRadius;
    out.dx = DX;
    out.dy = DY;
    auto use = [&report](const std::string& v)
    {
        if (std::find(report.used.begin(), report.used.end(), v) == report.used.end())
            report.used.push_back(v);
    };

    Projection p;
    if (nc_get_att_int(nc, NC_GLOBAL, "MAP_PROJ", &p.code) != NC_NOERR)
    {
        warn(report, "no MAP_PROJ attribute: the grid keeps DX and DY as given, not georeferenced");
        geo.scaleSource = "DX, DY as given";
        return true;
    }
    geo.projectionCode = p.code;
    geo.projection = projectionName(p.code);
    if (p.code == 0)
    {
        OSG_NOTICE << LC << path << ": MAP_PROJ 0, an idealised run: DX and DY as given, not georeferenced"
                   << std::endl;
        geo.scaleSource = "DX, DY as given";
        return true;
    }
    if (p.code != 1 && p.code != 2 && p.code != 3 && p.code != 6)
    {
        error = "WRF file " + path + ": MAP_PROJ " + std::to_string(p.code) +
                " is not a projection the reader places (1 Lambert conformal, 2 polar stereographic, "
                "3 Mercator, 6 latitude-longitude; 0 an idealised run)";
        return false;
    }
    const bool needTrue1 = p.code != 6, needTrue2 = p.code == 1, needStand = p.code != 6;
    const bool hasTrue1 = globalDouble(nc, "TRUELAT1", p.truelat1),
               hasTrue2 = globalDouble(nc, "TRUELAT2", p.truelat2),
               hasStand = globalDouble(nc, "STAND_LON", p.standLon);
    if ((needTrue1 && !hasTrue1) || (needTrue2 && !hasTrue2) || (needStand && !hasStand))
    {
        error = "WRF file " + path + ": MAP_PROJ " + std::to_string(p.code) + " (" + geo.projection +
                ") needs " + (needTrue2 ? "TRUELAT1, TRUELAT2" : "TRUELAT1") +
                " and STAND_LON (global attributes), missing";
        return false;
    }
    globalDouble(nc, "POLE_LAT", p.poleLat);
    globalDouble(nc, "POLE_LON", p.poleLon);
    const std::string bad = p.setUp();
    if (!bad.empty())
    {
        error = "WRF file " + path + ": MAP_PROJ " + std::to_string(p.code) + ": " + bad;
        return false;
    }
    geo.trueLatitude1 = p.truelat1;
    geo.trueLatitude2 = p.truelat2;
    geo.standardLongitude = p.standLon;
    const bool hasCentre = globalDouble(nc, "CEN_LAT", geo.centreLatitude) &&
                           globalDouble(nc, "CEN_LON", geo.centreLongitude) &&
                           std::fabs(geo.centreLatitude) <= 90.0;
    globalDouble(nc, "MOAD_CEN_LAT", geo.moadCentreLatitude);

    bool hasLatLon = false;
    if (!readLatLon(r, t, ny, nx, out.lat, out.lon, hasLatLon))
    {
        error = r.error;
        return false;
    }
    out.latLonInTime = hasLatLon && (hasTimeDimension(nc, "XLAT") || hasTimeDimension(nc, "XLONG"));
    if (hasLatLon)
    {
        use("XLAT");
        use("XLONG");
    }

    // The frame's origin: the grid's horizontal centre, from the (up to four) central mass points
    // averaged as unit vectors (the great-circle midpoint; sound at the pole and the date line).
    const std::size_t i0 = (nx - 1) / 2, i1 = nx / 2, j0 = (ny - 1) / 2, j1 = ny / 2;
    auto point = [&out, nx](std::size_t i, std::size_t j)
    { return unitVector(out.lat[j * nx + i], out.lon[j * nx + i]); };
    if (hasLatLon)
    {
        osg::Vec3d c = point(i0, j0) + point(i1, j0) + point(i0, j1) + point(i1, j1);
        c.normalize();
        geo.originLatitude = std::asin(std::max(-1.0, std::min(1.0, c.z()))) / kRadPerDeg;
        geo.originLongitude = std::atan2(c.y(), c.x()) / kRadPerDeg;
    }
    else if (hasCentre)
    {
        geo.originLatitude = geo.centreLatitude;
        geo.originLongitude = geo.centreLongitude;
        OSG_NOTICE << LC << path << ": no XLAT/XLONG: the grid's centre taken as CEN_LAT, CEN_LON"
                   << std::endl;
    }
    else
    {
        error = "WRF file " + path + ": MAP_PROJ " + std::to_string(p.code) +
                " but neither XLAT/XLONG nor CEN_LAT/CEN_LON: the grid cannot be placed";
        return false;
    }

    // The true distances between neighbouring mass points: x along rows, y along columns.
    const std::vector<std::string> mass = {"south_north", "west_east"},
                                   uPoints = {"south_north", "west_east_stag"},
                                   vPoints = {"south_north_stag", "west_east"};
    const bool conformal = p.code != 6;
    std::vector<double> sx, sy;
    double mMin = std::numeric_limits<double>::infinity(), mMax = -std::numeric_limits<double>::infinity();
    std::vector<std::string> sources;
    auto addSource = [&sources](const std::string& what)
    {
        if (std::find(sources.begin(), sources.end(), what) == sources.end())
            sources.push_back(what);
    };
    // A map-factor variable: its values checked, present = false when absent (or the wrong size).
    auto factors = [&](const char* name, const std::vector<std::string>& dims, std::size_t count,
                       std::vector<float>& values, bool& present)
    {
        present = false;
        int var;
        if (nc_inq_varid(nc, name, &var) != NC_NOERR)
            return true;
        if (!r.field(name, t, dims, values, true))
            return false;
        if (values.size() != count)
            return r.fail(std::string(name) + " has " + std::to_string(values.size()) + " values, expected " +
                          std::to_string(count));
        for (std::size_t c = 0; c < count; ++c)
            if (!(values[c] >= kMinMapFactor && values[c] <= kMaxMapFactor))
                return r.fail(std::string(name) + " = " + formatNumber(values[c]) + " at point " +
                              std::to_string(c) + " is not a map factor (expected " +
                              formatNumber(kMinMapFactor) + ".." + formatNumber(kMaxMapFactor) + ")");
        present = true;
        use(name);
        addSource(name);
        return true;
    };
    auto sample = [&](std::vector<double>& s, double D, double m)
    {
        s.push_back(D / m);
        mMin = std::min(mMin, m);
        mMax = std::max(mMax, m);
    };
    // One axis: the staggered factors between mass points, else the mass points' own (averaged
    // over neighbours), else the formulas at XLAT (the rotated pole: great circles of XLAT/XLONG).
    auto axis = [&](bool yAxis, std::vector<double>& s)
    {
        const double D = yAxis ? DY : DX;
        const std::size_t n = yAxis ? ny : nx;
        std::vector<float> f;
        bool present = false;
        const char* staggered[2] = {yAxis ? "MAPFAC_VY" : "MAPFAC_UX", yAxis ? "MAPFAC_V" : "MAPFAC_U"};
        for (int k = 0; k < (conformal ? 2 : 1) && !present; ++k)
            if (!factors(staggered[k], yAxis ? vPoints : uPoints, yAxis ? (ny + 1) * nx : ny * (nx + 1), f,
                         present))
                return false;
        if (present && n >= 2)
        {
            for (std::size_t j = 0; j < ny; ++j)
                for (std::size_t i = 0; i < nx; ++i)
                    if (yAxis ? j >= 1 : i >= 1)
                        sample(s, D, yAxis ? f[j * nx + i] : f[j * (nx + 1) + i]);
            return true;
        }
        present = false;
        const char* centred[2] = {yAxis ? "MAPFAC_MY" : "MAPFAC_MX", "MAPFAC_M"};
        for (int k = 0; k < (conformal ? 2 : 1) && !present; ++k)
            if (!factors(centred[k], mass, ny * nx, f, present))
                return false;
        if (!present && hasLatLon && !p.rotatedPole())
        {
            f.resize(ny * nx);
            for (std::size_t c = 0; c < ny * nx; ++c)
                f[c] = float(p.mapFactor(out.lat[c], yAxis));
            present = true;
            addSource("formulas at XLAT");
        }
        if (present)
        {
            for (std::size_t j = 0; j < ny; ++j)
                for (std::size_t i = 0; i < nx; ++i)
                {
                    const std::size_t c = j * nx + i;
                    if (n == 1)
                        sample(s, D, f[c]);
                    else if (yAxis ? j >= 1 : i >= 1)
                        sample(s, D, 0.5 * (double(f[c]) + double(f[yAxis ? c - nx : c - 1])));
                }
            return true;
        }
        if (hasLatLon && n >= 2)
        {
            // A rotated pole without map factors: the great circles between neighbours.
            for (std::size_t j = 0; j < ny; ++j)
                for (std::size_t i = 0; i < nx; ++i)
                    if (yAxis ? j >= 1 : i >= 1)
                    {
                        const std::size_t c = j * nx + i, b = yAxis ? c - nx : c - 1;
                        sample(s, D, D / greatCircle(out.lat[b], out.lon[b], out.lat[c], out.lon[c]));
                    }
            addSource("great circles of XLAT/XLONG");
            return true;
        }
        if (!p.rotatedPole())
        {
            sample(s, D, p.mapFactor(geo.originLatitude, yAxis));
            addSource("formulas at CEN_LAT");
            return true;
        }
        return r.fail("a rotated latitude-longitude grid (POLE_LAT " + formatNumber(p.poleLat) +
                      ") without map factors or XLAT/XLONG cannot be placed");
    };
    if (!axis(false, sx) || !axis(true, sy))
    {
        error = r.error;
        return false;
    }
    double sumX = 0.0, sumY = 0.0;
    for (double v : sx)
        sumX += v;
    for (double v : sy)
        sumY += v;
    out.dx = sumX / double(sx.size());
    out.dy = sumY / double(sy.size());
    if (!(out.dx > 0.0 && std::isfinite(out.dx) && out.dy > 0.0 && std::isfinite(out.dy)))
    {
        error = "WRF file " + path + ": the true grid spacing from " + geo.projection + " is not finite";
        return false;
    }
    double spread = 0.0;
    for (double v : sx)
        spread = std::max(spread, std::fabs(v / out.dx - 1.0));
    for (double v : sy)
        spread = std::max(spread, std::fabs(v / out.dy - 1.0));
    geo.spacingError = spread;
    geo.meanMapFactorX = DX / out.dx;
    geo.meanMapFactorY = DY / out.dy;
    geo.minMapFactor = mMin;
    geo.maxMapFactor = mMax;
    for (std::size_t k = 0; k < sources.size(); ++k)
        geo.scaleSource += (k ? ", " : "") + sources[k];

    // The frame's x axis: along the central rows at the centre, from XLAT/XLONG; the projection's
    // convergence without them.
    geo.gridRotation = p.rotation(geo.originLongitude);
    if (hasLatLon && nx >= 2)
    {
        const std::size_t a = i0 < i1 ? i0 : (i0 > 0 ? i0 - 1 : i0),
                          b = i0 < i1 ? i1 : std::min(nx - 1, i0 + 1);
        const osg::Vec3d d = point(b, j0) - point(a, j0) + point(b, j1) - point(a, j1);
        const double phi = geo.originLatitude * kRadPerDeg, lambda = geo.originLongitude * kRadPerDeg;
        const osg::Vec3d east(-std::sin(lambda), std::cos(lambda), 0.0),
            north(-std::sin(phi) * std::cos(lambda), -std::sin(phi) * std::sin(lambda), std::cos(phi));
        geo.gridRotation = std::atan2(d * north, d * east) / kRadPerDeg;
    }
    geo.valid = true;

    // The coordinates against the spacing: a file whose attributes and XLAT/XLONG disagree.
    if (hasLatLon && (nx >= 2 || ny >= 2))
    {
        double gx = 0.0, gy = 0.0;
        std::size_t kx = 0, ky = 0;
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
            {
                const std::size_t c = j * nx + i;
                if (i >= 1)
                {
                    gx += greatCircle(out.lat[c - 1], out.lon[c - 1], out.lat[c], out.lon[c]);
                    ++kx;
                }
                if (j >= 1)
                {
                    gy += greatCircle(out.lat[c - nx], out.lon[c - nx], out.lat[c], out.lon[c]);
                    ++ky;
                }
            }
        const double ex = kx ? std::fabs(gx / double(kx) / out.dx - 1.0) : 0.0,
                     ey = ky ? std::fabs(gy / double(ky) / out.dy - 1.0) : 0.0;
        if (std::max(ex, ey) > 0.01)
            warn(report,
                 "XLAT/XLONG put neighbouring mass points " +
                     formatNumber(std::round(kx ? gx / double(kx) : out.dx)) + " m (x) and " +
                     formatNumber(std::round(ky ? gy / double(ky) : out.dy)) +
                     " m (y) apart on average, DX and DY with " + geo.scaleSource + " " +
                     formatNumber(std::round(out.dx)) + " and " + formatNumber(std::round(out.dy)) +
                     " m: the file's projection and its coordinates disagree (placed with the latter)");
    }
    if (geo.spacingError > 0.005)
        warn(report,
             "the map factor goes from " + formatNumber(mMin) + " to " + formatNumber(mMax) +
                 " over the domain: on the volume's regular grid, distances between neighbouring cells "
                 "are off by up to " +
                 formatNumber(100.0 * geo.spacingError) + " % (a regular grid can hold no better)");
    return true;
}

// The domain's mass points at step t against those placed (a moving nest moves them): empty
// when they stay within a tenth of a cell, otherwise what moved.
std::string checkNotMoving(const std::string& path, int nc, std::size_t t, std::size_t ny, std::size_t nx,
                           const Placement& placed, std::string& error)
{
    Reader r{path, nc, std::string()};
    std::vector<float> lat, lon;
    bool present = false;
    if (!readLatLon(r, t, ny, nx, lat, lon, present))
    {
        error = r.error;
        return std::string();
    }
    if (!present)
        return std::string();
    double worst = 0.0;
    std::size_t at = 0;
    for (std::size_t c = 0; c < ny * nx; ++c)
    {
        const double d = greatCircle(placed.lat[c], placed.lon[c], lat[c], lon[c]);
        if (d > worst)
            worst = d, at = c;
    }
    const double cell = std::min(placed.dx, placed.dy);
    if (!(worst > kMovingNestCells * cell))
        return std::string();
    return "the domain moves between time steps (a moving nest): at step " + std::to_string(t) +
           " its mass point at column " + std::to_string(at % nx) + ", row " + std::to_string(at / nx) +
           " is " + formatNumber(std::round(worst)) + " m from where step 0 has it (" +
           formatNumber(worst / cell) +
           " cells; XLAT/XLONG change with Time). One grid would put the later steps' clouds off their "
           "ground: read the steps one by one with readWrf, each placed where it is";
}

} // namespace wrf
} // namespace osgClouds
