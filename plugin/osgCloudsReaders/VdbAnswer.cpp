/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The OpenVDB reader's request and answer, both ends (VdbGrid.h): compiled into the readers'
// library and into the reader process.
#include "VdbGrid.h"

#include <cmath>
#include <cstring>

namespace osgClouds
{

std::string checkVdbGridBudget(const std::string& what, std::uint64_t fx, std::uint64_t fy, std::uint64_t fz,
                               int downsample, std::uint64_t budget)
{
    const std::uint64_t n = std::uint64_t(downsample);
    auto cells = [](std::uint64_t f, std::uint64_t d) { return (f + d - 1) / d; };
    std::string error =
        checkVolumeBudget(what, cells(fx, n), cells(fy, n), cells(fz, n), kVdbBytesPerCell, budget);
    if (!error.empty())
    {
        // The smallest downsample that would fit.
        for (std::uint64_t d = n + 1; d <= 64; ++d)
            if (checkVolumeBudget("", cells(fx, d), cells(fy, d), cells(fz, d), kVdbBytesPerCell, budget)
                    .empty())
            {
                error += "; downsample=" + std::to_string(d) + " would fit";
                break;
            }
        return error;
    }
    const std::uint64_t wide = std::uint64_t(1) << 30;
    if (cells(fx, n) > wide || cells(fy, n) > wide || cells(fz, n) > wide)
        return what + " is too wide for a volume";
    return std::string();
}

// ---------------------------------------------------------------------------------------------
// The answer's bytes: "OSGCVDB" and a version byte, a kind byte (0 a grid, 1 an error); an error
// is a length (u32) and its text; a grid is its report (name length and name, active voxels,
// index box, voxel size, the counts, the largest density), its cells nx, ny, nz (i32) and their
// densities (f32), all in this machine's byte order (the two ends are one build on one machine).
namespace
{
const char kMagic[8] = {'O', 'S', 'G', 'C', 'V', 'D', 'B', 1};

template <typename T> void put(std::string& out, const T& v)
{
    out.append(reinterpret_cast<const char*>(&v), sizeof v);
}
void putText(std::string& out, const std::string& s)
{
    const std::string t = s.substr(0, kVdbMaxText);
    put(out, std::uint32_t(t.size()));
    out += t;
}

struct Reader
{
    const std::string& bytes;
    std::size_t at = 0;
    bool ok = true;
    template <typename T> T get()
    {
        T v{};
        if (!ok || bytes.size() - at < sizeof v)
        {
            ok = false;
            return v;
        }
        std::memcpy(&v, bytes.data() + at, sizeof v);
        at += sizeof v;
        return v;
    }
    std::string getText()
    {
        const std::uint32_t n = get<std::uint32_t>();
        if (!ok || n > kVdbMaxText || bytes.size() - at < n)
        {
            ok = false;
            return std::string();
        }
        std::string s = bytes.substr(at, n);
        at += n;
        return s;
    }
};
} // namespace

std::string encodeVdbError(const std::string& message)
{
    std::string out(kMagic, sizeof kMagic);
    put(out, std::uint8_t(1));
    putText(out, message);
    return out;
}

std::string encodeVdbGrid(const VdbGrid& grid)
{
    const VdbReport& r = grid.report;
    std::string out(kMagic, sizeof kMagic);
    put(out, std::uint8_t(0));
    putText(out, r.gridName);
    put(out, std::uint64_t(r.activeVoxels));
    for (int a = 0; a < 3; ++a)
        put(out, std::int32_t(r.indexMin[a]));
    for (int a = 0; a < 3; ++a)
        put(out, std::int32_t(r.indexMax[a]));
    put(out, r.voxelSize);
    put(out, std::uint64_t(r.negativeValues));
    put(out, std::uint64_t(r.nonFiniteValues));
    put(out, r.maxDensity);
    put(out, std::int32_t(grid.nx));
    put(out, std::int32_t(grid.ny));
    put(out, std::int32_t(grid.nz));
    out.append(reinterpret_cast<const char*>(grid.density.data()), grid.density.size() * sizeof(float));
    return out;
}

bool decodeVdbAnswer(const std::string& bytes, std::uint64_t budget, VdbGrid& grid, std::string& message,
                     std::string& error)
{
    grid = VdbGrid();
    message.clear();
    if (bytes.size() < sizeof kMagic + 1 || std::memcmp(bytes.data(), kMagic, sizeof kMagic) != 0)
    {
        error = "it does not start as an answer of this version of the reader";
        return false;
    }
    Reader in{bytes, sizeof kMagic};
    const std::uint8_t kind = in.get<std::uint8_t>();
    if (kind == 1)
    {
        message = in.getText();
        if (!in.ok || in.at != bytes.size() || message.empty())
        {
            error = "its error message is cut or empty";
            return false;
        }
        return true;
    }
    if (kind != 0)
    {
        error = "it is of an unknown kind " + std::to_string(int(kind));
        return false;
    }
    VdbReport& r = grid.report;
    r.gridName = in.getText();
    r.activeVoxels = in.get<std::uint64_t>();
    for (int a = 0; a < 3; ++a)
        r.indexMin[a] = in.get<std::int32_t>();
    for (int a = 0; a < 3; ++a)
        r.indexMax[a] = in.get<std::int32_t>();
    r.voxelSize = in.get<double>();
    r.negativeValues = std::size_t(in.get<std::uint64_t>());
    r.nonFiniteValues = std::size_t(in.get<std::uint64_t>());
    r.maxDensity = in.get<double>();
    grid.nx = in.get<std::int32_t>();
    grid.ny = in.get<std::int32_t>();
    grid.nz = in.get<std::int32_t>();
    if (!in.ok)
    {
        error = "it ends inside its header";
        return false;
    }
    if (grid.nx < 1 || grid.ny < 1 || grid.nz < 1)
    {
        error = "its grid has no cells";
        return false;
    }
    const std::string budgetError =
        checkVolumeBudget("its grid", std::uint64_t(grid.nx), std::uint64_t(grid.ny), std::uint64_t(grid.nz),
                          kVdbBytesPerCell, budget);
    if (!budgetError.empty())
    {
        error = budgetError;
        return false;
    }
    const std::size_t cells = std::size_t(grid.nx) * std::size_t(grid.ny) * std::size_t(grid.nz);
    if (bytes.size() - in.at != cells * sizeof(float))
    {
        error = "it holds " + std::to_string(bytes.size() - in.at) + " bytes of densities for " +
                std::to_string(cells) + " cells";
        return false;
    }
    if (!(std::isfinite(r.voxelSize) && r.voxelSize > 0.0) ||
        !(std::isfinite(r.maxDensity) && r.maxDensity >= 0.0))
    {
        error = "its voxel size or largest density is not a positive number";
        return false;
    }
    grid.density.resize(cells);
    std::memcpy(grid.density.data(), bytes.data() + in.at, cells * sizeof(float));
    for (float v : grid.density)
        if (!(std::isfinite(v) && v >= 0.0f))
        {
            error = "it holds a negative or non-finite density";
            return false;
        }
    return true;
}

std::vector<std::string> vdbReaderArguments(const VdbGridRequest& request)
{
    // Positional, after a protocol tag: a file or grid name may start with '-', which a parser of
    // options would take for one.
    return {"osgclouds_vdb_reader",
            kVdbReaderProtocol,
            request.path,
            request.grid,
            std::string(1, request.up),
            std::to_string(request.downsample),
            std::to_string(request.budget)};
}

} // namespace osgClouds
