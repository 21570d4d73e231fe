/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The wrfout reader: the definitions are at the top of <osgClouds/WrfReader>. The netCDF header
// guard and access are in WrfNetcdf.h, the placement on the Earth in WrfPlacement.h.
#include <osgClouds/Optics>
#include <osgClouds/WrfReader>

#include "common/Format.h"
#include "WrfNetcdf.h"
#include "WrfPlacement.h"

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
          << " implausible values (mixing ratio > 0.1 kg/kg, or air density from P, PB, T outside (0, 3] "
             "kg/m^3) "
             "taken as no cloud";
    return s.str();
}

namespace
{
using namespace wrf;

const double kGravity = 9.81;
const double kRd = 287.05;
// Beyond these the file is corrupt, not weather: hydrometeor mixing ratios reach a few 10 g/kg
// in the strongest convective cores, and air density stays under 1.5 kg/m^3 at the surface.
const double kMaxMixingRatio = 0.1;
const double kMaxAirDensity = 3.0;
const double kRdOverCp = 0.2857;

// An open wrfout file: its dimensions and grid spacing (DX, DY as given), read and checked once,
// and where its grid lies.
struct WrfFile
{
    NcFile file;
    std::size_t nt = 0, nz = 0, nzs = 0, ny = 0, nx = 0;
    double dx = 0.0, dy = 0.0;
    Placement placement;
};

bool openWrf(const std::string& path, const WrfOptions& options, WrfFile& w, WrfReport& report,
             std::string& error)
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
    auto use = [&report](const std::string& v)
    {
        if (std::find(report.used.begin(), report.used.end(), v) == report.used.end())
            report.used.push_back(v);
    };
    auto lack = [&report](const std::string& v)
    {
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
osg::ref_ptr<CloudVolume> remapStep(const std::string& path, const WrfFile& w, const ModelStep& step,
                                    int levels, double zBottom, double zTop, WrfReport& report,
                                    std::string& error)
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

// The ground of step t (WrfReport::surfaceHeight): HGT, the model's surface where it has none.
bool readSurface(const std::string& path, WrfFile& w, std::size_t t, const ModelStep& step, WrfReport& report,
                 std::string& error)
{
    Reader r{path, w.file.id, std::string()};
    std::vector<float> hgt;
    bool present = false;
    if (!r.field("HGT", t, {"south_north", "west_east"}, hgt, false, &present))
    {
        error = r.error;
        return false;
    }
    const std::size_t columns = w.ny * w.nx;
    if (present)
        report.used.push_back("HGT");
    else
        report.missing.push_back("HGT");
    report.surfaceHeight.assign(columns, 0.0f);
    report.surfaceFromModel = 0;
    for (std::size_t c = 0; c < columns; ++c)
    {
        const float h = present ? hgt[c] : std::numeric_limits<float>::quiet_NaN();
        if (std::isfinite(h) && h >= -500.0f && h <= 9000.0f)
            report.surfaceHeight[c] = h;
        else
        {
            report.surfaceHeight[c] = float(step.zw[c]);
            ++report.surfaceFromModel;
        }
    }
    if (present && report.surfaceFromModel > 0)
    {
        const std::string note = "HGT: " + std::to_string(report.surfaceFromModel) + " of " +
                                 std::to_string(columns) +
                                 " values not finite or not in [-500, 9000] m; the model's surface stands in";
        report.warnings.push_back(note);
        OSG_WARN << LC << path << ": " << note << std::endl;
    }
    return true;
}

// Places w's grid from step t, into the report too.
bool place(const std::string& path, WrfFile& w, std::size_t t, WrfReport& report, std::string& error)
{
    if (!placeGrid(path, w.file.id, t, w.ny, w.nx, w.dx, w.dy, w.placement, report, error))
        return false;
    report.geo = w.placement.geo;
    report.centreLatitude = report.geo.originLatitude;
    report.centreLongitude = report.geo.originLongitude;
    OSG_NOTICE << LC << path << ": " << report.geo.summary() << "; cells " << formatNumber(w.placement.dx)
               << " x " << formatNumber(w.placement.dy) << " m (DX, DY " << formatNumber(w.dx) << ", "
               << formatNumber(w.dy) << ")" << std::endl;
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
    if (!readStep(path, w, std::size_t(options.timeStep), options, steps[0], report, error) ||
        !readSurface(path, w, std::size_t(options.timeStep), steps[0], report, error))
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
        if (!readStep(path, w, t, options, steps[t], report, error) ||
            (t == 0 && !readSurface(path, w, 0, steps[0], report, error)))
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