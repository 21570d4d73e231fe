/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The wrfout reader: the definitions are at the top of <osgClouds/WrfReader>.
#include <osgClouds/Optics>
#include <osgClouds/WrfReader>

#include "Format.h"

#include <netcdf.h>

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdint>
#include <cstring>
#include <limits>
#include <sstream>
#include <utility>
#include <vector>

#define LC "[osgClouds::WrfReader] "

namespace osgClouds
{

std::vector<WrfSpecies> WrfSpecies::defaults()
{
    return {{"QCLOUD", 10e-6, 1000.0, 0.9999, 0.05},
            {"QICE", 30e-6, 917.0, 0.9999, 0.05},
            {"QSNOW", 250e-6, 100.0, 0.999, 0.02},
            {"QRAIN", 500e-6, 1000.0, 0.999, 0.02},
            {"QGRAUP", 500e-6, 400.0, 0.999, 0.02}};
}

std::string WrfOptions::validate() const
{
    if (timeStep < 0)
        return "WrfOptions: timeStep = " + std::to_string(timeStep) + " is negative";
    if (levels < 0 || levels > 2048)
        return "WrfOptions: levels = " + std::to_string(levels) + " is not in [0, 2048]";
    if (species.empty())
        return "WrfOptions: no species to read";
    for (const WrfSpecies& s : species)
        if (!(s.effectiveRadius > 0.0 && std::isfinite(s.effectiveRadius)) ||
            !(s.density > 0.0 && std::isfinite(s.density)) || !(s.albedo >= 0.0 && s.albedo <= 1.0) ||
            !(s.rayleighShare >= 0.0 && s.rayleighShare <= 1.0))
            return "WrfOptions: species " + s.variable +
                   " needs effectiveRadius > 0, density > 0, albedo and rayleighShare in [0, 1]";
    return std::string();
}

std::string WrfReport::summary() const
{
    std::ostringstream s;
    s << file << ": " << westEast << " x " << southNorth << " x " << bottomTop << " model cells, "
      << times.size() << " time steps; read";
    for (const std::string& u : used)
        s << " " << u;
    if (!missing.empty())
    {
        s << "; missing";
        for (const std::string& m : missing)
            s << " " << m;
    }
    s << "; " << negativeMixingRatios << " negative and " << nonFiniteValues
      << " non-finite mixing ratios taken as 0";
    if (implausibleValues > 0)
        s << "; " << implausibleValues
          << " implausible values (mixing ratio > 0.1 kg/kg, or air density from P, PB, T outside (0, 3] kg/m^3) "
             "taken as no cloud";
    return s.str();
}

namespace
{
const double kGravity = 9.81;
const double kRd = 287.05;
// Beyond these the file is corrupt, not weather: hydrometeor mixing ratios reach a few 10 g/kg
// in the strongest convective cores, and air density stays under 1.5 kg/m^3 at the surface.
const double kMaxMixingRatio = 0.1;
const double kMaxAirDensity = 3.0;
const double kRdOverCp = 0.2857;

// The header of a classic netCDF file (CDF-1, CDF-2, CDF-5), walked before libnetcdf opens it:
// every count and every name and attribute it declares must fit in the bytes the file has. The
// library allocates what a header declares before it reads it (2 GB for a corrupt attribute of a
// 20 kB file, found by fuzz_wrf). Empty when the header is sound or the file is not classic
// netCDF (netCDF-4 files are HDF5, left to the library); otherwise what is wrong.
class ClassicHeader
{
public:
    /** bytes: the start of a file of fileSize bytes. */
    ClassicHeader(std::vector<unsigned char> bytes, std::uint64_t fileSize) : _b(std::move(bytes)), _size(fileSize) {}

    /** True when check() ran out of the bytes given before the header's end. */
    bool stopped() const { return _stopped; }

    std::string check()
    {
        if (_b.size() < 4 || _b[0] != 'C' || _b[1] != 'D' || _b[2] != 'F')
            return std::string();
        const int version = _b[3];
        if (version != 1 && version != 2 && version != 5)
            return "not a netCDF version it knows (CDF-" + std::to_string(version) + ")";
        _wide = version == 5;
        _pos = 4;
        std::uint64_t value = 0;
        if (!count(value)) // numrecs
            return _error;
        if (!list(0x0A, [this] {
                std::uint64_t length = 0;
                return name() && count(length);
            }))
            return _error;
        if (!attributes())
            return _error;
        if (!list(0x0B, [this, version] {
                std::uint64_t dims = 0, dim = 0, size = 0, type = 0, begin = 0;
                if (!name() || !count(dims) || !fits(dims, _wide ? 8u : 4u, "a variable's dimensions"))
                    return false;
                for (std::uint64_t d = 0; d < dims; ++d)
                    if (!count(dim))
                        return false;
                return attributes() && word(type) && count(size) && (version == 1 ? word(begin) : quad(begin));
            }))
            return _error;
        return std::string();
    }

private:
    bool fail(const std::string& what)
    {
        _error = "corrupt netCDF header at byte " + std::to_string(_pos) + ": " + what;
        return false;
    }
    // The walk reached the end of the bytes read, short of the file's end: sound so far.
    bool stop()
    {
        _error.clear();
        _stopped = true;
        return false;
    }
    bool word(std::uint64_t& v)
    {
        if (_b.size() - _pos < 4)
            return _b.size() < _size ? stop() : fail("the file ends inside the header");
        v = (std::uint64_t(_b[_pos]) << 24) | (std::uint64_t(_b[_pos + 1]) << 16) |
            (std::uint64_t(_b[_pos + 2]) << 8) | std::uint64_t(_b[_pos + 3]);
        _pos += 4;
        return true;
    }
    bool quad(std::uint64_t& v)
    {
        std::uint64_t hi = 0, lo = 0;
        if (!word(hi) || !word(lo))
            return false;
        v = (hi << 32) | lo;
        return true;
    }
    bool count(std::uint64_t& v) { return _wide ? quad(v) : word(v); }
    // n items of at least itemBytes each must fit in what is left.
    bool fits(std::uint64_t n, std::uint64_t itemBytes, const char* what)
    {
        const std::uint64_t left = _size - _pos;
        if (itemBytes > 0 && n > left / itemBytes)
            return fail(std::string(what) + " declare " + std::to_string(n) + " items, more than the " +
                        std::to_string(left) + " bytes left hold");
        return true;
    }
    bool skipPadded(std::uint64_t bytes, const char* what)
    {
        const std::uint64_t padded = (bytes + 3u) / 4u * 4u;
        if (bytes > _size - _pos || padded > _size - _pos)
            return fail(std::string(what) + " of " + std::to_string(bytes) + " bytes runs past the end of the file (" +
                        std::to_string(_size) + " bytes)");
        if (padded > _b.size() - _pos)
            return stop();
        _pos += std::size_t(padded);
        return true;
    }
    bool name()
    {
        std::uint64_t length = 0;
        return count(length) && skipPadded(length, "a name");
    }
    // ABSENT (two zeros) or tag, count, items.
    template <class Item> bool list(std::uint64_t tag, Item item)
    {
        std::uint64_t t = 0, n = 0;
        if (!word(t) || !count(n))
            return false;
        if (t == 0 && n == 0)
            return true;
        if (t != tag)
            return fail("an unknown list tag " + std::to_string(t));
        if (!fits(n, 8u, "a list"))
            return false;
        for (std::uint64_t i = 0; i < n; ++i)
            if (!item())
                return false;
        return true;
    }
    bool attributes()
    {
        return list(0x0C, [this] {
            std::uint64_t type = 0, n = 0;
            if (!name() || !word(type) || !count(n))
                return false;
            static const std::uint64_t sizes[12] = {0, 1, 1, 2, 4, 4, 8, 1, 2, 4, 8, 8};
            if (type < 1 || type > (_wide ? 11u : 6u))
                return fail("an attribute of unknown type " + std::to_string(type));
            if (!fits(n, sizes[type], "an attribute's values"))
                return false;
            return skipPadded(n * sizes[type], "an attribute");
        });
    }

    std::vector<unsigned char> _b;
    std::uint64_t _size = 0;
    std::size_t _pos = 0;
    bool _wide = false;
    bool _stopped = false;
    std::string _error;
};

// Only the header is read: it ends before the first variable's data (the real WRF sample's is
// 38 kB). The first megabyte, and up to 16 MB when the header goes on past it; a longer header is
// walked as far as that and the rest left to the library.
const std::size_t kHeaderBytes[] = {std::size_t(1) << 20, std::size_t(16) << 20};

std::string checkClassicHeader(const std::string& path)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        return std::string(); // nc_open says why
    std::uint64_t size = 0;
    if (std::fseek(f, 0, SEEK_END) == 0)
    {
        const long end = std::ftell(f);
        size = end > 0 ? std::uint64_t(end) : 0;
    }
    std::string result;
    for (std::size_t limit : kHeaderBytes)
    {
        std::vector<unsigned char> bytes(std::size_t(std::min<std::uint64_t>(size, limit)));
        std::rewind(f);
        bytes.resize(std::fread(bytes.data(), 1, bytes.size(), f));
        ClassicHeader header(std::move(bytes), size);
        result = header.check();
        if (!header.stopped())
            break;
    }
    std::fclose(f);
    return result;
}

// A netCDF-4 file is HDF5: its superblock (at byte 0, or 512, 1024, ... after a user block) gives
// the file's end address (HDF5 File Format Specification, section II.A, superblock versions 0 to
// 3). Empty when the file has as many bytes or is not HDF5; otherwise it is truncated, and the
// message says by how much. The library would only say "HDF error" when it reads past the end.
std::string checkHdf5Length(const std::string& path)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        return std::string();
    std::uint64_t size = 0;
    if (std::fseek(f, 0, SEEK_END) == 0)
    {
        const long end = std::ftell(f);
        size = end > 0 ? std::uint64_t(end) : 0;
    }
    static const unsigned char signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
    std::string result;
    for (std::uint64_t at = 0; at + 8 <= size; at = at == 0 ? 512 : 2 * at)
    {
        unsigned char b[64] = {0};
        if (std::fseek(f, long(at), SEEK_SET) != 0)
            break;
        const std::size_t got = std::fread(b, 1, sizeof(b), f);
        if (got < 8 || std::memcmp(b, signature, 8) != 0)
            continue;
        const int version = b[8];
        std::size_t offsets = 0, first = 0;
        if (version == 0 || version == 1)
        {
            offsets = b[13];
            first = version == 0 ? 24 : 28;
        }
        else if (version == 2 || version == 3)
        {
            offsets = b[9];
            first = 12;
        }
        if ((offsets != 2 && offsets != 4 && offsets != 8) || first + 3 * offsets > got)
            break; // not a superblock the check knows: the library says what it can
        auto address = [&b, offsets](std::size_t from) {
            std::uint64_t v = 0;
            for (std::size_t k = 0; k < offsets; ++k)
                v |= std::uint64_t(b[from + k]) << (8 * k);
            return v;
        };
        const std::uint64_t undefined = offsets == 8 ? ~std::uint64_t(0) : (std::uint64_t(1) << (8 * offsets)) - 1;
        const std::uint64_t base = address(first), end = address(first + 2 * offsets);
        if (base != undefined && end != undefined && end <= ~std::uint64_t(0) - base && base + end > size)
            result = "truncated: the file has " + std::to_string(size) + " bytes, its HDF5 (netCDF-4) superblock says " +
                     std::to_string(base + end) + " (" + std::to_string(base + end - size) +
                     " missing: cut short in a copy or a download?)";
        break;
    }
    std::fclose(f);
    return result;
}

// The library's message for status, and what an HDF5 error means for a file that opened.
std::string ncMessage(int status)
{
    std::string m = nc_strerror(status);
    if (status == NC_EHDFERR || status == NC_ECANTREAD || status == NC_EFILEMETA || status == NC_EDIMMETA ||
        status == NC_EATTMETA || status == NC_EVARMETA)
        m += " (the file is truncated or corrupt)";
    return m;
}

// An open netCDF file, closed on every way out.
struct NcFile
{
    int id = -1;
    ~NcFile()
    {
        if (id >= 0)
            nc_close(id);
    }
};

struct Reader
{
    const std::string& path;
    int nc;
    std::string error;

    bool fail(const std::string& what)
    {
        if (error.empty())
            error = "WRF file " + path + ": " + what;
        return false;
    }

    bool dim(const char* name, std::size_t& length, bool required = true)
    {
        int id;
        if (nc_inq_dimid(nc, name, &id) != NC_NOERR)
            return required ? fail(std::string("no dimension ") + name + " (not a WRF file?)") : false;
        if (nc_inq_dimlen(nc, id, &length) != NC_NOERR)
            return fail(std::string("dimension ") + name + " unreadable");
        if (required && length == 0)
            return fail(std::string("dimension ") + name + " has length 0");
        return true;
    }

    /** Reads variable name at time t into out; its spatial dimensions must be exactly dims (a
     *  leading Time dimension is optional). present = false (and no error) when the variable is
     *  absent and optional. */
    bool field(const char* name, std::size_t t, const std::vector<std::string>& dims, std::vector<float>& out,
               bool required, bool* present = nullptr)
    {
        int var;
        if (nc_inq_varid(nc, name, &var) != NC_NOERR)
        {
            if (present)
                *present = false;
            return required ? fail(std::string("no variable ") + name) : true;
        }
        if (present)
            *present = true;
        int ndims = 0;
        int ids[NC_MAX_VAR_DIMS];
        nc_inq_varndims(nc, var, &ndims);
        nc_inq_vardimid(nc, var, ids);
        std::size_t start[NC_MAX_VAR_DIMS] = {0}, count[NC_MAX_VAR_DIMS] = {0};
        int first = 0;
        char dimName[NC_MAX_NAME + 1];
        if (ndims == int(dims.size()) + 1)
        {
            nc_inq_dimname(nc, ids[0], dimName);
            if (std::string(dimName) != "Time")
                return fail(std::string(name) + "'s first dimension is " + dimName + ", not Time");
            std::size_t nt = 0;
            nc_inq_dimlen(nc, ids[0], &nt);
            if (t >= nt)
                return fail(std::string(name) + " has " + std::to_string(nt) + " time steps, step " +
                            std::to_string(t) + " asked for");
            start[0] = t;
            count[0] = 1;
            first = 1;
        }
        else if (ndims != int(dims.size()))
            return fail(std::string(name) + " has " + std::to_string(ndims) + " dimensions, expected " +
                        std::to_string(dims.size()) + " (or " + std::to_string(dims.size() + 1) +
                        " with Time)");
        std::size_t total = 1;
        for (std::size_t d = 0; d < dims.size(); ++d)
        {
            nc_inq_dimname(nc, ids[first + d], dimName);
            if (dims[d] != dimName)
                return fail(std::string(name) + "'s dimension " + std::to_string(d) + " is " + dimName +
                            ", expected " + dims[d] + " (staggered sizes do not match?)");
            std::size_t len = 0;
            nc_inq_dimlen(nc, ids[first + d], &len);
            count[first + d] = len;
            total *= len;
        }
        out.resize(total);
        const int status = nc_get_vara_float(nc, var, start, count, out.data());
        if (status != NC_NOERR)
            return fail(std::string("cannot read ") + name + ": " + ncMessage(status));
        return true;
    }
};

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
                       formatValue(truelat1) + " and " + formatValue(truelat2);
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
                       formatValue(truelat1);
        }
        else if (code == 3)
        {
            if (!(std::fabs(truelat1) < 90.0))
                return "Mercator needs TRUELAT1 in (-90, 90), it is " + formatValue(truelat1);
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
struct Placement
{
    double dx = 0.0, dy = 0.0;
    GeoReference geo;
    std::vector<float> lat, lon;
    bool latLonInTime = false;
};

bool globalDouble(int nc, const char* name, double& value)
{
    return nc_get_att_double(nc, NC_GLOBAL, name, &value) == NC_NOERR && std::isfinite(value);
}

// True when variable name has a leading Time dimension.
bool hasTimeDimension(int nc, const char* name)
{
    int var = -1, ndims = 0, ids[NC_MAX_VAR_DIMS];
    char dimName[NC_MAX_NAME + 1];
    if (nc_inq_varid(nc, name, &var) != NC_NOERR || nc_inq_varndims(nc, var, &ndims) != NC_NOERR || ndims < 1 ||
        nc_inq_vardimid(nc, var, ids) != NC_NOERR || nc_inq_dimname(nc, ids[0], dimName) != NC_NOERR)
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
            return r.fail("XLAT, XLONG = " + formatValue(lat[c]) + ", " + formatValue(lon[c]) + " at column " +
                          std::to_string(c % nx) + ", row " + std::to_string(c / nx) +
                          " is not a latitude and longitude");
    return true;
}

// Places the grid of step t (the definitions are at the top of <osgClouds/WrfReader>).
bool placeGrid(const std::string& path, int nc, std::size_t t, std::size_t ny, std::size_t nx, double DX, double DY,
               Placement& out, WrfReport& report, std::string& error)
{
    Reader r{path, nc, std::string()};
    GeoReference& geo = out.geo;
    geo = GeoReference();
    geo.gridDx = DX;
    geo.gridDy = DY;
    geo.earthRadius = kEarthRadius;
    out.dx = DX;
    out.dy = DY;
    auto use = [&report](const std::string& v) {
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
    const bool hasTrue1 = globalDouble(nc, "TRUELAT1", p.truelat1), hasTrue2 = globalDouble(nc, "TRUELAT2", p.truelat2),
               hasStand = globalDouble(nc, "STAND_LON", p.standLon);
    if ((needTrue1 && !hasTrue1) || (needTrue2 && !hasTrue2) || (needStand && !hasStand))
    {
        error = "WRF file " + path + ": MAP_PROJ " + std::to_string(p.code) + " (" + geo.projection + ") needs " +
                (needTrue2 ? "TRUELAT1, TRUELAT2" : "TRUELAT1") + " and STAND_LON (global attributes), missing";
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
                           globalDouble(nc, "CEN_LON", geo.centreLongitude) && std::fabs(geo.centreLatitude) <= 90.0;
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
    auto point = [&out, nx](std::size_t i, std::size_t j) {
        return unitVector(out.lat[j * nx + i], out.lon[j * nx + i]);
    };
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
        OSG_NOTICE << LC << path << ": no XLAT/XLONG: the grid's centre taken as CEN_LAT, CEN_LON" << std::endl;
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
    auto addSource = [&sources](const std::string& what) {
        if (std::find(sources.begin(), sources.end(), what) == sources.end())
            sources.push_back(what);
    };
    // A map-factor variable: its values checked, present = false when absent (or the wrong size).
    auto factors = [&](const char* name, const std::vector<std::string>& dims, std::size_t count,
                       std::vector<float>& values, bool& present) {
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
                return r.fail(std::string(name) + " = " + formatValue(values[c]) + " at point " + std::to_string(c) +
                              " is not a map factor (expected " + formatValue(kMinMapFactor) + ".." +
                              formatValue(kMaxMapFactor) + ")");
        present = true;
        use(name);
        addSource(name);
        return true;
    };
    auto sample = [&](std::vector<double>& s, double D, double m) {
        s.push_back(D / m);
        mMin = std::min(mMin, m);
        mMax = std::max(mMax, m);
    };
    // One axis: the staggered factors between mass points, else the mass points' own (averaged
    // over neighbours), else the formulas at XLAT (the rotated pole: great circles of XLAT/XLONG).
    auto axis = [&](bool yAxis, std::vector<double>& s) {
        const double D = yAxis ? DY : DX;
        const std::size_t n = yAxis ? ny : nx;
        std::vector<float> f;
        bool present = false;
        const char* staggered[2] = {yAxis ? "MAPFAC_VY" : "MAPFAC_UX", yAxis ? "MAPFAC_V" : "MAPFAC_U"};
        for (int k = 0; k < (conformal ? 2 : 1) && !present; ++k)
            if (!factors(staggered[k], yAxis ? vPoints : uPoints, yAxis ? (ny + 1) * nx : ny * (nx + 1), f, present))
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
        return r.fail("a rotated latitude-longitude grid (POLE_LAT " + formatValue(p.poleLat) +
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
        const std::size_t a = i0 < i1 ? i0 : (i0 > 0 ? i0 - 1 : i0), b = i0 < i1 ? i1 : std::min(nx - 1, i0 + 1);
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
            warn(report, "XLAT/XLONG put neighbouring mass points " +
                             formatValue(std::round(kx ? gx / double(kx) : out.dx)) + " m (x) and " +
                             formatValue(std::round(ky ? gy / double(ky) : out.dy)) +
                             " m (y) apart on average, DX and DY with " + geo.scaleSource + " " +
                             formatValue(std::round(out.dx)) + " and " + formatValue(std::round(out.dy)) +
                             " m: the file's projection and its coordinates disagree (placed with the latter)");
    }
    if (geo.spacingError > 0.005)
        warn(report, "the map factor goes from " + formatValue(mMin) + " to " + formatValue(mMax) +
                         " over the domain: on the volume's regular grid, distances between neighbouring cells "
                         "are off by up to " +
                         formatValue(100.0 * geo.spacingError) + " % (a regular grid can hold no better)");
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
           " its mass point at column " + std::to_string(at % nx) + ", row " + std::to_string(at / nx) + " is " +
           formatValue(std::round(worst)) + " m from where step 0 has it (" + formatValue(worst / cell) +
           " cells; XLAT/XLONG change with Time). One grid would put the later steps' clouds off their "
           "ground: read the steps one by one with readWrf, each placed where it is";
}

// An open wrfout file: its dimensions and grid spacing (DX, DY as given), read and checked once,
// and where its grid lies.
struct WrfFile
{
    NcFile file;
    std::size_t nt = 0, nz = 0, nzs = 0, ny = 0, nx = 0;
    double dx = 0.0, dy = 0.0;
    Placement placement;
};

bool openWrf(const std::string& path, const WrfOptions& options, WrfFile& w, WrfReport& report, std::string& error)
{
    NcFile& file = w.file;
    std::size_t &nt = w.nt, &nz = w.nz, &nzs = w.nzs, &ny = w.ny, &nx = w.nx;
    double &dx = w.dx, &dy = w.dy;
    error = options.validate();
    if (!error.empty())
        return false;

    std::string header = checkClassicHeader(path);
    if (header.empty())
        header = checkHdf5Length(path);
    if (!header.empty())
    {
        error = "WRF file " + path + ": " + header;
        return false;
    }
    const int status = nc_open(path.c_str(), NC_NOWRITE, &file.id);
    if (status != NC_NOERR)
    {
        file.id = -1;
        error = "WRF file " + path + ": cannot open as netCDF: " + ncMessage(status);
        return false;
    }
    Reader r{path, file.id, std::string()};

    if (!r.dim("Time", nt) || !r.dim("bottom_top", nz) || !r.dim("bottom_top_stag", nzs) ||
        !r.dim("south_north", ny) || !r.dim("west_east", nx))
    {
        error = r.error;
        return false;
    }
    report.westEast = int(nx);
    report.southNorth = int(ny);
    report.bottomTop = int(nz);
    if (nzs != nz + 1)
    {
        error = "WRF file " + path + ": bottom_top_stag is " + std::to_string(nzs) +
                ", expected bottom_top + 1 = " + std::to_string(nz + 1);
        return false;
    }
    // Times: char [Time, DateStrLen] (the string dimension's name varies between files).
    {
        int var;
        std::size_t len = 0;
        int ids[2];
        int ndims = 0;
        if (nc_inq_varid(file.id, "Times", &var) == NC_NOERR &&
            nc_inq_varndims(file.id, var, &ndims) == NC_NOERR && ndims == 2 &&
            nc_inq_vardimid(file.id, var, ids) == NC_NOERR &&
            nc_inq_dimlen(file.id, ids[1], &len) == NC_NOERR)
        {
            std::vector<char> chars(nt * len + 1, 0);
            if (nc_get_var_text(file.id, var, chars.data()) == NC_NOERR)
                for (std::size_t t = 0; t < nt; ++t)
                    report.times.push_back(std::string(&chars[t * len], strnlen(&chars[t * len], len)));
        }
        if (report.times.size() != nt)
        {
            report.times.clear();
            for (std::size_t t = 0; t < nt; ++t)
                report.times.push_back(std::to_string(t));
        }
    }
    if (nc_get_att_double(file.id, NC_GLOBAL, "DX", &dx) != NC_NOERR ||
        nc_get_att_double(file.id, NC_GLOBAL, "DY", &dy) != NC_NOERR || !(dx > 0.0) || !(dy > 0.0) ||
        !std::isfinite(dx) || !std::isfinite(dy))
    {
        error =
            "WRF file " + path + ": global attributes DX and DY (grid spacing, m) missing or not positive";
        return false;
    }
    // The model's cells are read into about 100 bytes each (the state and species fields, the
    // extinction and weights in double), the volume's cells into 52 (remap sums and the volume).
    const std::uint64_t budget = options.memoryBudget ? options.memoryBudget : defaultVolumeBudget();
    const std::uint64_t levels = options.levels > 0 ? std::uint64_t(options.levels) : 2u * nz;
    error = checkVolumeBudget("WRF file " + path + ": model grid", nx, ny, nzs, 100.0, budget);
    if (error.empty())
        error = checkVolumeBudget("WRF file " + path + ": volume", nx, ny, levels, 52.0, budget);
    return error.empty();
}

// One time step on the model's levels: extinction, scattering, the two lobes' weights, and the
// heights of the w levels.
struct ModelStep
{
    std::vector<double> beta, scatter, wRayleigh, wSchlick, zw;
    double zBottom = 0.0, zTop = 0.0, modelTop = 0.0;
};

bool readStep(const std::string& path, WrfFile& w, std::size_t t, const WrfOptions& options, ModelStep& step,
              WrfReport& report, std::string& error)
{
    const std::size_t nz = w.nz, nzs = w.nzs, ny = w.ny, nx = w.nx;
    Reader r{path, w.file.id, std::string()};
    const std::vector<std::string> mass = {"bottom_top", "south_north", "west_east"};
    const std::vector<std::string> stag = {"bottom_top_stag", "south_north", "west_east"};
    std::vector<float> P, PB, T, QV, PH, PHB;
    if (!r.field("P", t, mass, P, true) || !r.field("PB", t, mass, PB, true) ||
        !r.field("T", t, mass, T, true) || !r.field("PH", t, stag, PH, true) ||
        !r.field("PHB", t, stag, PHB, true))
    {
        error = r.error;
        return false;
    }
    auto use = [&report](const std::string& v) {
        if (std::find(report.used.begin(), report.used.end(), v) == report.used.end())
            report.used.push_back(v);
    };
    auto lack = [&report](const std::string& v) {
        if (std::find(report.missing.begin(), report.missing.end(), v) == report.missing.end())
            report.missing.push_back(v);
    };
    for (const char* v : {"P", "PB", "T", "PH", "PHB"})
        use(v);
    bool hasQv = false;
    if (!r.field("QVAPOR", t, mass, QV, false, &hasQv))
    {
        error = r.error;
        return false;
    }
    if (hasQv)
        use("QVAPOR");
    else
        lack("QVAPOR");

    // Per model cell: extinction, scattering-weighted albedo, and the two lobes' weights.
    const std::size_t cells = nz * ny * nx;
    std::vector<double>&beta = step.beta, &scatter = step.scatter, &wRayleigh = step.wRayleigh,
                        &wSchlick = step.wSchlick;
    beta.assign(cells, 0.0);
    scatter.assign(cells, 0.0);
    wRayleigh.assign(cells, 0.0);
    wSchlick.assign(cells, 0.0);
    std::vector<double> rhoAir(cells, 0.0);
    for (std::size_t c = 0; c < cells; ++c)
    {
        const double p = double(P[c]) + double(PB[c]);
        const double theta = double(T[c]) + 300.0;
        const double qv = hasQv && std::isfinite(QV[c]) ? std::max(0.0, double(QV[c])) : 0.0;
        const double tAir = theta * std::pow(std::max(p, 1.0) / 1e5, kRdOverCp);
        const double rho = p / (kRd * tAir * (1.0 + 0.608 * qv));
        if (std::isfinite(rho) && rho > 0.0 && rho <= kMaxAirDensity)
            rhoAir[c] = rho;
        else
            ++report.implausibleValues; // a corrupt state: no cloud in the cell
    }
    int speciesRead = 0;
    std::vector<float> q;
    for (const WrfSpecies& s : options.species)
    {
        bool present = false;
        if (!r.field(s.variable.c_str(), t, mass, q, false, &present))
        {
            error = r.error;
            return false;
        }
        if (!present)
        {
            lack(s.variable);
            continue;
        }
        use(s.variable);
        ++speciesRead;
        const double factor = 3.0 / (2.0 * s.density * s.effectiveRadius);
        for (std::size_t c = 0; c < cells; ++c)
        {
            double v = double(q[c]);
            if (!std::isfinite(v))
            {
                ++report.nonFiniteValues;
                continue;
            }
            if (v < 0.0)
            {
                ++report.negativeMixingRatios;
                continue;
            }
            if (v > kMaxMixingRatio)
            {
                ++report.implausibleValues;
                continue;
            }
            const double b = factor * rhoAir[c] * v;
            beta[c] += b;
            scatter[c] += b * s.albedo;
            wRayleigh[c] += b * s.rayleighShare;
            wSchlick[c] += b * (1.0 - s.rayleighShare);
        }
    }
    if (speciesRead == 0)
    {
        error = "WRF file " + path + ": none of the hydrometeor species asked for is in the file";
        return false;
    }

    // Heights of the w levels per column, and the grid's vertical span.
    std::vector<double>& zw = step.zw;
    zw.resize(nzs * ny * nx);
    double zBottom = std::numeric_limits<double>::infinity(), zTop = -std::numeric_limits<double>::infinity(),
           modelTop = -std::numeric_limits<double>::infinity();
    for (std::size_t k = 0; k < nzs; ++k)
        for (std::size_t c = 0; c < ny * nx; ++c)
        {
            const double z = (double(PH[k * ny * nx + c]) + double(PHB[k * ny * nx + c])) / kGravity;
            if (!std::isfinite(z))
            {
                error = "WRF file " + path + ": PH + PHB is not finite at level " + std::to_string(k);
                return false;
            }
            zw[k * ny * nx + c] = z;
            if (k == 0)
                zBottom = std::min(zBottom, z);
            modelTop = std::max(modelTop, z);
        }
    for (std::size_t k = 0; k < nz; ++k)
        for (std::size_t c = 0; c < ny * nx; ++c)
        {
            if (!(zw[(k + 1) * ny * nx + c] > zw[k * ny * nx + c]))
            {
                error = "WRF file " + path + ": the heights (PH + PHB) / g do not increase at level " +
                        std::to_string(k);
                return false;
            }
            if (beta[k * ny * nx + c] > 0.0)
                zTop = std::max(zTop, zw[(k + 1) * ny * nx + c]);
        }
    step.zBottom = zBottom;
    step.zTop = zTop; // -inf when the step is clear
    step.modelTop = modelTop;
    return true;
}

// Conservative remapping of one step onto levels uniform levels from zBottom to zTop.
osg::ref_ptr<CloudVolume> remapStep(const std::string& path, const WrfFile& w, const ModelStep& step, int levels,
                                    double zBottom, double zTop, WrfReport& report, std::string& error)
{
    const std::size_t nz = w.nz, ny = w.ny, nx = w.nx;
    const double dx = w.placement.dx, dy = w.placement.dy;
    const std::vector<double>&beta = step.beta, &scatter = step.scatter, &wRayleigh = step.wRayleigh,
                              &wSchlick = step.wSchlick, &zw = step.zw;
    const double dz = (zTop - zBottom) / levels;

    // Conservative remapping column by column: target cell m takes sum_k beta_k overlap(k, m) / dz.
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(int(nx), int(ny), levels,
                                 osg::Vec3d(-0.5 * dx * double(nx), -0.5 * dy * double(ny), zBottom),
                                 osg::Vec3d(dx, dy, dz));
    const std::size_t out = f.grid.voxelCount();
    std::vector<double> ob(out, 0.0), os(out, 0.0), o0(out, 0.0), o1(out, 0.0);
    for (std::size_t c = 0; c < ny * nx; ++c)
        for (std::size_t k = 0; k < nz; ++k)
        {
            const std::size_t mc = k * ny * nx + c;
            if (!(beta[mc] > 0.0))
                continue;
            const double lo = zw[k * ny * nx + c], hi = zw[(k + 1) * ny * nx + c];
            report.columnDepthModel += beta[mc] * (hi - lo);
            const int m0 = std::max(0, int(std::floor((lo - zBottom) / dz)));
            const int m1 = std::min(levels - 1, int(std::floor((hi - zBottom) / dz)));
            for (int m = m0; m <= m1; ++m)
            {
                const double a = std::max(lo, zBottom + m * dz), b = std::min(hi, zBottom + (m + 1) * dz);
                if (!(b > a))
                    continue;
                const double share = (b - a) / dz;
                const std::size_t oc = std::size_t(m) * ny * nx + c;
                ob[oc] += beta[mc] * share;
                os[oc] += scatter[mc] * share;
                o0[oc] += wRayleigh[mc] * share;
                o1[oc] += wSchlick[mc] * share;
            }
        }
    f.extinction.resize(out);
    f.albedo.resize(out);
    f.phaseWeights.resize(2 * out);
    for (std::size_t c = 0; c < out; ++c)
    {
        f.extinction[c] = float(ob[c]);
        f.albedo[c] = ob[c] > 0.0 ? float(std::min(1.0, os[c] / ob[c])) : 1.0f;
        f.phaseWeights[2 * c] = float(o0[c]);
        f.phaseWeights[2 * c + 1] = float(o1[c]);
        report.columnDepthVolume += double(f.extinction[c]) * dz;
    }
    f.lobes = PhaseLobes::rayleighSchlick(optics::schlickKFromG(0.85));
    f.geo = w.placement.geo;

    CloudVolume::Report volumeReport;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(f), CloudVolume::REPAIR, volumeReport);
    if (!volume)
    {
        error = "WRF file " + path + ": " + volumeReport.error;
        return nullptr;
    }
    volume->setName(path);
    return volume;
}

// The vertical span of steps: from the lowest surface to the top of the highest layer holding
// any hydrometeor (the model top when all are clear).
void spanOf(const std::vector<ModelStep>& steps, double& zBottom, double& zTop)
{
    zBottom = std::numeric_limits<double>::infinity();
    zTop = -std::numeric_limits<double>::infinity();
    double modelTop = -std::numeric_limits<double>::infinity();
    for (const ModelStep& s : steps)
    {
        zBottom = std::min(zBottom, s.zBottom);
        zTop = std::max(zTop, s.zTop);
        modelTop = std::max(modelTop, s.modelTop);
    }
    if (!std::isfinite(zTop))
        zTop = modelTop;
}

// Places w's grid from step t, into the report too.
bool place(const std::string& path, WrfFile& w, std::size_t t, WrfReport& report, std::string& error)
{
    if (!placeGrid(path, w.file.id, t, w.ny, w.nx, w.dx, w.dy, w.placement, report, error))
        return false;
    report.geo = w.placement.geo;
    report.centreLatitude = report.geo.originLatitude;
    report.centreLongitude = report.geo.originLongitude;
    OSG_NOTICE << LC << path << ": " << report.geo.summary() << "; cells " << formatValue(w.placement.dx)
               << " x " << formatValue(w.placement.dy) << " m (DX, DY " << formatValue(w.dx) << ", "
               << formatValue(w.dy) << ")" << std::endl;
    return true;
}

// Seconds of a WRF time string "YYYY-MM-DD_hh:mm:ss" since 1970 (UTC); false when it is not one.
bool wrfSeconds(const std::string& text, double& seconds)
{
    int Y, M, D, h, m, sec;
    char sep;
    if (std::sscanf(text.c_str(), "%d-%d-%d%c%d:%d:%d", &Y, &M, &D, &sep, &h, &m, &sec) != 7 || M < 1 ||
        M > 12 || D < 1 || D > 31 || h < 0 || h > 23 || m < 0 || m > 59 || sec < 0 || sec > 60)
        return false;
    // Days from the civil date (proleptic Gregorian), as in the usual days-from-civil formula.
    const int y = Y - (M <= 2);
    const int era = (y >= 0 ? y : y - 399) / 400;
    const int yoe = y - era * 400;
    const int doy = (153 * (M + (M > 2 ? -3 : 9)) + 2) / 5 + D - 1;
    const int doe = yoe * 365 + yoe / 4 - yoe / 100 + doy;
    const double days = double(era) * 146097.0 + double(doe) - 719468.0;
    seconds = days * 86400.0 + h * 3600.0 + m * 60.0 + sec;
    return true;
}
} // namespace

osg::ref_ptr<CloudVolume> readWrf(const std::string& path, const WrfOptions& options, WrfReport& report,
                                  std::string& error)
{
    report = WrfReport();
    report.file = path;
    WrfFile w;
    if (!openWrf(path, options, w, report, error))
        return nullptr;
    if (std::size_t(options.timeStep) >= w.nt)
    {
        error = "WRF file " + path + ": time step " + std::to_string(options.timeStep) +
                " asked for, the file has " + std::to_string(w.nt);
        return nullptr;
    }
    if (!place(path, w, std::size_t(options.timeStep), report, error))
        return nullptr;
    std::vector<ModelStep> steps(1);
    if (!readStep(path, w, std::size_t(options.timeStep), options, steps[0], report, error))
        return nullptr;
    double zBottom, zTop;
    spanOf(steps, zBottom, zTop);
    const int levels = options.levels > 0 ? options.levels : int(2 * w.nz);
    osg::ref_ptr<CloudVolume> volume = remapStep(path, w, steps[0], levels, zBottom, zTop, report, error);
    if (volume)
        OSG_NOTICE << LC << report.summary() << std::endl;
    return volume;
}

osg::ref_ptr<CloudVolumeSequence> readWrfSequence(const std::string& path, const WrfOptions& options,
                                                  WrfReport& report, std::string& error)
{
    report = WrfReport();
    report.file = path;
    WrfFile w;
    if (!openWrf(path, options, w, report, error))
        return nullptr;
    if (!place(path, w, 0, report, error))
        return nullptr;
    if (w.placement.latLonInTime)
        for (std::size_t t = 1; t < w.nt; ++t)
        {
            const std::string moving = checkNotMoving(path, w.file.id, t, w.ny, w.nx, w.placement, error);
            if (!error.empty())
                return nullptr;
            if (!moving.empty())
            {
                error = "WRF file " + path + ": " + moving;
                return nullptr;
            }
        }
    // Every step is kept on the model levels until the common span is known.
    std::vector<ModelStep> steps(w.nt);
    for (std::size_t t = 0; t < w.nt; ++t)
        if (!readStep(path, w, t, options, steps[t], report, error))
            return nullptr;
    double zBottom, zTop;
    spanOf(steps, zBottom, zTop);
    const int levels = options.levels > 0 ? options.levels : int(2 * w.nz);

    // Step times in seconds from the first; without readable time strings, one hour apart.
    std::vector<double> seconds(w.nt);
    bool parsed = true;
    for (std::size_t t = 0; t < w.nt && parsed; ++t)
        parsed = wrfSeconds(report.times[t], seconds[t]) && (t == 0 || seconds[t] > seconds[t - 1]);
    if (!parsed)
        OSG_WARN << LC << path << ": the Times strings are not increasing dates; steps taken one hour apart"
                 << std::endl;
    osg::ref_ptr<CloudVolumeSequence> sequence = new CloudVolumeSequence;
    sequence->setName(path);
    report.stepSeconds.clear();
    for (std::size_t t = 0; t < w.nt; ++t)
    {
        const double at = parsed ? seconds[t] - seconds[0] : 3600.0 * double(t);
        osg::ref_ptr<CloudVolume> volume = remapStep(path, w, steps[t], levels, zBottom, zTop, report, error);
        if (!volume || !sequence->addStep(at, volume.get(), error))
            return nullptr;
        steps[t] = ModelStep(); // free the model levels as soon as the step is on the grid
        report.stepSeconds.push_back(at);
    }
    OSG_NOTICE << LC << report.summary() << std::endl;
    return sequence;
}


} // namespace osgClouds
