/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudVolume>
#include <osgClouds/Optics>

#include "common/CellWalk.h"
#include "common/Format.h"

#include <osg/Notify>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <limits>
#include <locale>
#include <new>
#include <sstream>

#include <unistd.h>

#define LC "[osgClouds::CloudVolume] "

namespace osgClouds
{
namespace
{
// Largest number of cells a grid may have, 2^31: a linear cell index then fits the unsigned
// 32-bit arithmetic of shaders and of a 32-bit size_t.
const std::uint64_t kMaxCells = std::uint64_t(1) << 31;

std::string formatVec(const osg::Vec3d& v)
{
    return "(" + formatNumber(v.x()) + ", " + formatNumber(v.y()) + ", " + formatNumber(v.z()) + ")";
}

bool isFinite(const osg::Vec3d& v)
{
    return std::isfinite(v.x()) && std::isfinite(v.y()) && std::isfinite(v.z());
}

std::string spacingError(const char* name, double value)
{
    if (std::isfinite(value) && value >= VolumeGrid::kMinSpacing && value <= VolumeGrid::kMaxSpacing)
        return std::string();
    return std::string("VolumeGrid: ") + name + " = " + formatNumber(value) + " m is not in [" +
           formatNumber(VolumeGrid::kMinSpacing) + ", " + formatNumber(VolumeGrid::kMaxSpacing) + "] m";
}

// Product of the dimensions of a grid with no negative dimension, saturated at UINT64_MAX. Each
// factor is below 2^31, so nx * ny cannot overflow and only the last product needs a check.
std::uint64_t cellProduct(int nx, int ny, int nz)
{
    const std::uint64_t xy = std::uint64_t(nx) * std::uint64_t(ny);
    if (nz != 0 && xy > std::numeric_limits<std::uint64_t>::max() / std::uint64_t(nz))
        return std::numeric_limits<std::uint64_t>::max();
    return xy * std::uint64_t(nz);
}

struct CellIndex
{
    int i;
    int j;
    int k;
};

CellIndex cellOfIndex(const VolumeGrid& grid, std::size_t index)
{
    const std::size_t nx = std::size_t(grid.nx);
    const std::size_t nxy = nx * std::size_t(grid.ny);
    return CellIndex{int(index % nx), int((index / nx) % std::size_t(grid.ny)), int(index / nxy)};
}

std::string cellText(const VolumeGrid& grid, std::size_t index)
{
    const CellIndex c = cellOfIndex(grid, index);
    std::ostringstream out;
    out << "(" << c.i << ", " << c.j << ", " << c.k << ")";
    return out.str();
}
} // namespace

// ---------------------------------------------------------------------------------------------
// Memory budget of readers

std::uint64_t defaultVolumeBudget()
{
    if (const char* text = std::getenv("OSGCLOUDS_VOLUME_BUDGET_MB"))
    {
        char* end = nullptr;
        const double mb = std::strtod(text, &end);
        if (end != text && *end == 0 && std::isfinite(mb) && mb > 0.0 && mb < 1e12)
            return std::uint64_t(mb * 1024.0 * 1024.0);
        OSG_WARN << "[osgClouds] OSGCLOUDS_VOLUME_BUDGET_MB=" << text
                 << " is not a positive number of MB; using half the physical memory" << std::endl;
    }
    const long pages = sysconf(_SC_PHYS_PAGES), pageSize = sysconf(_SC_PAGESIZE);
    if (pages <= 0 || pageSize <= 0)
        return std::uint64_t(4) << 30; // unknown: 4 GiB
    return std::uint64_t(pages) * std::uint64_t(pageSize) / 2u;
}

std::string checkVolumeBudget(const std::string& what, std::uint64_t nx, std::uint64_t ny, std::uint64_t nz,
                              double bytesPerCell, std::uint64_t budget)
{
    // In double: 2^64 cells of any size are far beyond every budget, and no product wraps.
    const double cells = double(nx) * double(ny) * double(nz);
    const double bytes = cells * bytesPerCell;
    if (bytes <= double(budget))
        return std::string();
    std::ostringstream out;
    out.precision(4);
    out << what << ": " << nx << " x " << ny << " x " << nz << " cells need " << bytes / 1048576.0
        << " MB, over the memory budget of " << double(budget) / 1048576.0
        << " MB (OSGCLOUDS_VOLUME_BUDGET_MB, or coarsen the grid)";
    return out.str();
}

// ---------------------------------------------------------------------------------------------
// VolumeGrid

VolumeGrid VolumeGrid::uniform(int nx, int ny, int nz, const osg::Vec3d& origin, const osg::Vec3d& spacing)
{
    VolumeGrid grid;
    grid.nx = nx;
    grid.ny = ny;
    grid.nz = nz;
    grid.origin = origin;
    grid.dx = spacing.x();
    grid.dy = spacing.y();
    if (nz > 0)
    {
        // Each level from its index, not by accumulation, so the levels do not drift.
        grid.zLevels.resize(std::size_t(nz) + 1);
        for (int k = 0; k <= nz; ++k)
            grid.zLevels[std::size_t(k)] = double(k) * spacing.z();
    }
    return grid;
}

std::size_t VolumeGrid::voxelCount() const
{
    if (nx <= 0 || ny <= 0 || nz <= 0)
        return 0;
    const std::uint64_t n = cellProduct(nx, ny, nz);
    return n > std::numeric_limits<std::size_t>::max() ? std::numeric_limits<std::size_t>::max()
                                                       : std::size_t(n);
}

bool VolumeGrid::isUniformZ(double relTol) const
{
    if (zLevels.size() < 3)
        return true;
    const double dz0 = zLevels[1] - zLevels[0];
    for (std::size_t k = 1; k + 1 < zLevels.size(); ++k)
        if (!(std::abs((zLevels[k + 1] - zLevels[k]) - dz0) <= relTol * std::abs(dz0)))
            return false;
    return true;
}

osg::BoundingBoxd VolumeGrid::bounds() const
{
    if (voxelCount() == 0 || zLevels.size() != std::size_t(nz) + 1)
        return osg::BoundingBoxd();
    const cellwalk::GridAxes axes(*this);
    return osg::BoundingBoxd(axes.axis[0].lo(), axes.axis[1].lo(), axes.axis[2].lo(), axes.axis[0].hi(),
                             axes.axis[1].hi(), axes.axis[2].hi());
}

bool VolumeGrid::sameAs(const VolumeGrid& o) const
{
    return nx == o.nx && ny == o.ny && nz == o.nz && origin == o.origin && dx == o.dx && dy == o.dy &&
           zLevels == o.zLevels;
}

std::string VolumeGrid::validate() const
{
    const int dims[3] = {nx, ny, nz};
    const char* names[3] = {"nx", "ny", "nz"};
    for (int a = 0; a < 3; ++a)
        if (dims[a] < 0)
            return std::string("VolumeGrid: ") + names[a] + " = " + std::to_string(dims[a]) + " is negative";

    const std::uint64_t cells = cellProduct(nx, ny, nz);
    if (cells > kMaxCells || cells > std::uint64_t(std::numeric_limits<std::size_t>::max()))
    {
        std::ostringstream out;
        out << "VolumeGrid: " << nx << " x " << ny << " x " << nz << " = "
            << formatNumber(double(nx) * double(ny) * double(nz)) << " cells exceeds the limit of "
            << kMaxCells << " cells";
        return out.str();
    }

    if (!isFinite(origin))
        return "VolumeGrid: origin = " + formatVec(origin) + " m is not finite";
    std::string error = spacingError("dx", dx);
    if (error.empty())
        error = spacingError("dy", dy);
    if (!error.empty())
        return error;

    // Any zero dimension makes an empty grid; its levels may be left out, and when given they must
    // be right.
    const bool empty = nx == 0 || ny == 0 || nz == 0;
    if (empty && zLevels.empty())
        return std::string();
    if (zLevels.size() != std::size_t(nz) + 1)
    {
        std::ostringstream out;
        out << "VolumeGrid: zLevels has " << zLevels.size() << " values, expected nz + 1 = " << nz + 1;
        return out.str();
    }
    for (std::size_t k = 0; k < zLevels.size(); ++k)
    {
        const std::string level = "zLevels[" + std::to_string(k) + "]";
        if (!std::isfinite(zLevels[k]))
            return "VolumeGrid: " + level + " = " + formatNumber(zLevels[k]) + " m is not finite";
        if (k == 0)
            continue;
        const std::string below = "zLevels[" + std::to_string(k - 1) + "]";
        if (!(zLevels[k] > zLevels[k - 1]))
            return "VolumeGrid: " + level + " = " + formatNumber(zLevels[k]) + " m is not above " + below +
                   " = " + formatNumber(zLevels[k - 1]) + " m (levels must increase strictly)";
        // Levels made as k * spacing (uniform()) differ by a few ulps from spacing itself; the
        // slack of 1e-9 keeps a grid at the spacing limit valid.
        const double thickness = zLevels[k] - zLevels[k - 1];
        if (!(thickness >= kMinSpacing * (1.0 - 1e-9) && thickness <= kMaxSpacing * (1.0 + 1e-9)))
            return "VolumeGrid: level " + std::to_string(k - 1) + " thickness " + level + " - " + below +
                   " = " + formatNumber(thickness) + " m is not in [" + formatNumber(kMinSpacing) + ", " +
                   formatNumber(kMaxSpacing) + "] m";
    }
    return std::string();
}

// ---------------------------------------------------------------------------------------------
// PhaseLobes

PhaseLobes PhaseLobes::rayleighSchlick(double k)
{
    PhaseLobes lobes;
    lobes.count = 2;
    lobes.kind = glm::ivec4(optics::CLOUDS_PHASE_RAYLEIGH, optics::CLOUDS_PHASE_SCHLICK, 0, 0);
    lobes.param = glm::dvec4(0.0, k, 0.0, 0.0);
    return lobes;
}

PhaseLobes PhaseLobes::single(int kind, double param)
{
    PhaseLobes lobes;
    lobes.count = 1;
    lobes.kind = glm::ivec4(kind, 0, 0, 0);
    lobes.param = glm::dvec4(param, 0.0, 0.0, 0.0);
    return lobes;
}

bool PhaseLobes::sameAs(const PhaseLobes& o) const
{
    return count == o.count && kind == o.kind && param == o.param;
}

std::string PhaseLobes::validate() const
{
    if (count < 0 || count > 4)
        return "PhaseLobes: count = " + std::to_string(count) + " is not in [0, 4]";
    for (int i = 0; i < count; ++i)
    {
        const std::string lobe = "[" + std::to_string(i) + "]";
        const int k = kind[i];
        if (k != optics::CLOUDS_PHASE_ISOTROPIC && k != optics::CLOUDS_PHASE_RAYLEIGH &&
            k != optics::CLOUDS_PHASE_SCHLICK && k != optics::CLOUDS_PHASE_HG)
            return "PhaseLobes: kind" + lobe + " = " + std::to_string(k) +
                   " is not a phase kind (0 isotropic, 1 rayleigh, 2 schlick, 3 hg)";
        if (!std::isfinite(param[i]))
            return "PhaseLobes: param" + lobe + " = " + formatNumber(param[i]) + " is not finite";
        if (std::abs(param[i]) > 1.0)
            return "PhaseLobes: param" + lobe + " = " + formatNumber(param[i]) + " is not in [-1, 1]";
    }
    return std::string();
}

// ---------------------------------------------------------------------------------------------
// CloudVolume::Report

std::size_t CloudVolume::Report::repaired() const
{
    return nonFiniteExtinction + negativeExtinction + nonFiniteAlbedo + albedoOutOfRange + badPhaseWeight;
}

std::string CloudVolume::Report::summary() const
{
    if (!ok())
        return "rejected: " + error;
    std::ostringstream out;
    out << "repaired " << repaired() << " values (" << nonFiniteExtinction << " non-finite extinction -> 0, "
        << negativeExtinction << " negative extinction -> 0, " << nonFiniteAlbedo
        << " non-finite albedo -> mean, " << albedoOutOfRange << " albedo outside [0, 1] -> clamped, "
        << badPhaseWeight << " bad phase weights -> 0); " << zeroPhaseWeights
        << " cells with extinction > 0 and no phase weight (isotropic)";
    return out.str();
}

// ---------------------------------------------------------------------------------------------
// GeoReference

std::string GeoReference::summary() const
{
    if (!valid)
        return "not georeferenced (projection " + projection + ")";
    std::ostringstream out;
    out.imbue(std::locale::classic());
    out.precision(7);
    out << projection << " (code " << projectionCode << "), frame origin " << originLatitude << ", "
        << originLongitude << " deg, x axis " << std::round(gridRotation * 1e4) / 1e4
        << " deg from east; map factor " << minMapFactor << ".." << maxMapFactor << " (" << scaleSource
        << "), neighbour spacing within " << std::round(spacingError * 1e6) / 1e4 << " %";
    return out.str();
}

// ---------------------------------------------------------------------------------------------
// CloudVolume

void CloudVolume::Fields::setUniformPhaseWeights(const std::vector<float>& lobeWeights)
{
    const std::size_t cells = grid.voxelCount();
    phaseWeights.resize(cells * lobeWeights.size());
    for (std::size_t c = 0; c < cells; ++c)
        std::copy(lobeWeights.begin(), lobeWeights.end(), phaseWeights.begin() + c * lobeWeights.size());
}

CloudVolume::CloudVolume() {}

CloudVolume::CloudVolume(const CloudVolume& rhs, const osg::CopyOp& copyop)
    : osg::Object(rhs, copyop), _grid(rhs._grid), _lobes(rhs._lobes), _extinction(rhs._extinction),
      _albedo(rhs._albedo), _phaseWeights(rhs._phaseWeights), _report(rhs._report), _geo(rhs._geo),
      _maxExtinction(rhs._maxExtinction)
{
}

CloudVolume::~CloudVolume() {}

namespace
{
osg::ref_ptr<CloudVolume> reject(CloudVolume::Report& report, const std::string& error)
{
    report = CloudVolume::Report();
    report.error = error;
    OSG_WARN << LC << "rejected: " << error << std::endl;
    return osg::ref_ptr<CloudVolume>();
}

std::string badValueError(const std::string& field, const std::string& where, float value, const char* what,
                          std::size_t total)
{
    std::ostringstream out;
    out << "CloudVolume: " << field << " " << where << " = " << formatNumber(value) << " " << what << " ("
        << total << " bad " << field << " value" << (total == 1 ? "" : "s") << " in all)";
    return out.str();
}
} // namespace

bool CloudVolume::assignFields(Fields fields, RepairPolicy policy, Report& report)
{
    osg::ref_ptr<CloudVolume> made = create(std::move(fields), policy, report);
    if (!made)
        return false;
    _grid = made->_grid;
    _lobes = made->_lobes;
    _extinction.swap(made->_extinction);
    _albedo.swap(made->_albedo);
    _phaseWeights.swap(made->_phaseWeights);
    _report = made->_report;
    _geo = made->_geo;
    _maxExtinction = made->_maxExtinction;
    return true;
}

osg::ref_ptr<CloudVolume> CloudVolume::create(Fields fields, RepairPolicy policy, Report& report)
{
    report = Report();
    const bool repair = policy == REPAIR;

    std::string error = fields.grid.validate();
    if (error.empty())
        error = fields.lobes.validate();
    if (!error.empty())
        return reject(report, error);

    const VolumeGrid& grid = fields.grid;
    const std::size_t n = grid.voxelCount();
    const std::size_t lobes = std::size_t(fields.lobes.count);

    if (fields.extinction.size() != n)
    {
        std::ostringstream out;
        out << "CloudVolume: extinction has " << fields.extinction.size() << " values, the grid has " << n
            << " cells";
        return reject(report, out.str());
    }
    const bool broadcastAlbedo = fields.albedo.size() == 1;
    if (fields.albedo.size() != n && !broadcastAlbedo)
    {
        std::ostringstream out;
        out << "CloudVolume: albedo has " << fields.albedo.size() << " values, expected 1 or " << n
            << " (one per cell)";
        return reject(report, out.str());
    }
    if (!fields.phaseWeights.empty() && fields.phaseWeights.size() != n * lobes)
    {
        std::ostringstream out;
        out << "CloudVolume: phaseWeights has " << fields.phaseWeights.size() << " values, expected 0 or "
            << n * lobes << " (" << lobes << " lobes x " << n << " cells)";
        return reject(report, out.str());
    }

    try
    {
        // Extinction. -0 passes (it compares equal to 0).
        std::vector<float>& extinction = fields.extinction;
        float maxExtinction = 0.0f;
        std::size_t firstBad = n;
        float firstValue = 0.0f;
        for (std::size_t c = 0; c < n; ++c)
        {
            const float v = extinction[c];
            if (std::isfinite(v) && v >= 0.0f)
            {
                maxExtinction = std::max(maxExtinction, v);
                continue;
            }
            if (firstBad == n)
            {
                firstBad = c;
                firstValue = v;
            }
            if (std::isfinite(v))
                ++report.negativeExtinction;
            else
                ++report.nonFiniteExtinction;
            extinction[c] = 0.0f;
        }
        if (!repair && firstBad != n)
            return reject(report,
                          badValueError("extinction", "at cell " + cellText(grid, firstBad), firstValue,
                                        std::isfinite(firstValue) ? "is negative" : "is not finite",
                                        report.nonFiniteExtinction + report.negativeExtinction));

        // Albedo. A non-finite albedo says nothing about the cell, so it takes the mean of the
        // usable ones (clamped first, so that the mean itself is in [0, 1]); an out-of-range one
        // is most likely a rounding or unit slip near the bound, so it is clamped.
        std::vector<float>& albedo = fields.albedo;
        double finiteSum = 0.0;
        std::size_t finiteCount = 0;
        for (float v : albedo)
            if (std::isfinite(v))
            {
                finiteSum += std::min(std::max(double(v), 0.0), 1.0);
                ++finiteCount;
            }
        const float fill = finiteCount > 0 ? float(finiteSum / double(finiteCount)) : 1.0f;
        firstBad = albedo.size();
        for (std::size_t c = 0; c < albedo.size(); ++c)
        {
            const float v = albedo[c];
            if (v >= 0.0f && v <= 1.0f)
                continue;
            if (firstBad == albedo.size())
            {
                firstBad = c;
                firstValue = v;
            }
            if (std::isfinite(v))
            {
                ++report.albedoOutOfRange;
                albedo[c] = std::min(std::max(v, 0.0f), 1.0f);
            }
            else
            {
                ++report.nonFiniteAlbedo;
                albedo[c] = fill;
            }
        }
        if (!repair && firstBad != albedo.size())
            return reject(report,
                          badValueError("albedo",
                                        broadcastAlbedo ? std::string("(one value for every cell)")
                                                        : "at cell " + cellText(grid, firstBad),
                                        firstValue,
                                        std::isfinite(firstValue) ? "is not in [0, 1]" : "is not finite",
                                        report.nonFiniteAlbedo + report.albedoOutOfRange));
        if (broadcastAlbedo)
        {
            const float value = albedo[0];
            albedo.assign(n, value);
        }

        // Phase weights: a weight is a scattering coefficient, so a negative or non-finite one
        // carries no usable share and becomes 0 (which the optics code would do anyway).
        std::vector<float>& weights = fields.phaseWeights;
        if (weights.empty())
            weights.assign(n * lobes, 1.0f);
        else
        {
            firstBad = weights.size();
            for (std::size_t w = 0; w < weights.size(); ++w)
            {
                const float v = weights[w];
                if (std::isfinite(v) && v >= 0.0f)
                    continue;
                if (firstBad == weights.size())
                {
                    firstBad = w;
                    firstValue = v;
                }
                ++report.badPhaseWeight;
                weights[w] = 0.0f;
            }
            if (!repair && firstBad != weights.size())
                return reject(report,
                              badValueError("phaseWeights",
                                            "at cell " + cellText(grid, firstBad / lobes) + ", lobe " +
                                                std::to_string(firstBad % lobes),
                                            firstValue,
                                            std::isfinite(firstValue) ? "is negative" : "is not finite",
                                            report.badPhaseWeight));
        }
        // With no lobes at all the volume is isotropic by declaration, which is not worth a count.
        if (lobes > 0)
            for (std::size_t c = 0; c < n; ++c)
            {
                if (!(extinction[c] > 0.0f))
                    continue;
                bool any = false;
                for (std::size_t l = 0; l < lobes && !any; ++l)
                    any = weights[c * lobes + l] > 0.0f;
                if (!any)
                    ++report.zeroPhaseWeights;
            }

        osg::ref_ptr<CloudVolume> volume = new CloudVolume;
        volume->_grid = std::move(fields.grid);
        volume->_lobes = fields.lobes;
        volume->_extinction = std::move(extinction);
        volume->_albedo = std::move(albedo);
        volume->_phaseWeights = std::move(weights);
        volume->_maxExtinction = maxExtinction;
        volume->_report = report;
        volume->_geo = std::move(fields.geo);

        // OSG_WARN and OSG_NOTICE expand to an if statement: the braces keep the else attached.
        if (report.repaired() > 0)
        {
            OSG_WARN << LC << report.summary() << std::endl;
        }
        else if (report.zeroPhaseWeights > 0)
        {
            OSG_NOTICE << LC << report.summary() << std::endl;
        }
        return volume;
    }
    catch (const std::bad_alloc&)
    {
        return reject(report, "CloudVolume: out of memory for the fields of " + std::to_string(n) + " cells");
    }
}

optics::PhaseMixture CloudVolume::phaseMixture(int i, int j, int k) const
{
    optics::PhaseMixture m;
    m.kind = _lobes.kind;
    m.param = _lobes.param;
    m.beta = glm::dvec4(0.0);
    const std::size_t lobes = std::size_t(_lobes.count);
    const std::size_t base = _grid.index(i, j, k) * lobes;
    for (std::size_t l = 0; l < lobes; ++l)
        m.beta[int(l)] = double(_phaseWeights[base + l]);
    return m;
}

bool CloudVolume::cellAt(const osg::Vec3d& p, int& i, int& j, int& k) const
{
    if (_extinction.empty())
        return false;
    // The half-open rule of cellwalk::GridAxis, the one the walks in opticalDepth() use, so a point
    // and a ray agree on which side of a boundary they are.
    const cellwalk::GridAxes axes(_grid);
    const int ci = axes.axis[0].cellOf(p.x());
    const int cj = axes.axis[1].cellOf(p.y());
    const int ck = axes.axis[2].cellOf(p.z());
    if (ci < 0 || cj < 0 || ck < 0)
        return false;
    i = ci;
    j = cj;
    k = ck;
    return true;
}

double CloudVolume::opticalDepth(const osg::Vec3d& a, const osg::Vec3d& b) const
{
    if (_extinction.empty())
        return 0.0;
    if (!isFinite(a) || !isFinite(b))
        return std::numeric_limits<double>::quiet_NaN();

    // The segment is p(s) = a + s h, s in [0, 2], with h = (b - a) / 2 formed as b/2 - a/2: finite
    // for any finite a and b, where b - a may overflow.
    const double pa[3] = {a.x(), a.y(), a.z()};
    const double h[3] = {0.5 * b.x() - 0.5 * a.x(), 0.5 * b.y() - 0.5 * a.y(), 0.5 * b.z() - 0.5 * a.z()};
    if (h[0] == 0.0 && h[1] == 0.0 && h[2] == 0.0)
        return 0.0;

    double sum = 0.0;
    cellwalk::GridAxes(_grid).walk(pa, h, 2.0,
                                   [&](const cellwalk::CellSpan& span)
                                   {
                                       sum += double(_extinction[span.index]) * (span.t1 - span.t0);
                                       return true;
                                   });

    // |h| scaled by its largest component, so that squaring cannot overflow or underflow.
    const double m = std::max(std::abs(h[0]), std::max(std::abs(h[1]), std::abs(h[2])));
    const double hx = h[0] / m, hy = h[1] / m, hz = h[2] / m;
    const double length = m * std::sqrt(hx * hx + hy * hy + hz * hz);
    return sum * length;
}

// ---------------------------------------------------------------------------------------------
// Coarsening

} // namespace osgClouds
