/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The OpenVDB reader as the host sees it: the definitions are at the top of <osgClouds/VdbReader>.
// The file is parsed by OpenVDB in a process of its own (osgclouds_vdb_reader, VdbGrid.h); this
// side checks what comes back and makes the volume.
#include "ChildProcess.h"
#include "VdbGrid.h"

#include <osgClouds/Optics>

#include <osg/Notify>
#include <osgDB/FileUtils>

#include <unistd.h>

#include <cmath>
#include <cstdlib>
#include <cstring>
#include <exception>
#include <limits>
#include <sstream>

#define LC "[osgClouds::VdbReader] "

namespace osgClouds
{

std::string VdbOptions::validate() const
{
    auto positive = [](double v) { return std::isfinite(v) && v > 0.0; };
    std::ostringstream out;
    if (!(std::isfinite(extinctionScale) && extinctionScale >= 0.0 && extinctionScale <= 1e3))
        out << "VdbOptions: extinctionScale = " << extinctionScale << " 1/m is not in [0, 1000]";
    else if (!positive(metresPerUnit) || metresPerUnit > 1e6)
        out << "VdbOptions: metresPerUnit = " << metresPerUnit << " is not in (0, 1e6]";
    else if (!std::isfinite(baseAltitude) || std::fabs(baseAltitude) > 1e6)
        out << "VdbOptions: baseAltitude = " << baseAltitude << " m is not in [-1e6, 1e6]";
    else if (up != 'y' && up != 'z')
        out << "VdbOptions: up = '" << up << "' is not 'y' or 'z'";
    else if (downsample < 1 || downsample > 64)
        out << "VdbOptions: downsample = " << downsample << " is not in [1, 64]";
    else if (!(albedo >= 0.0 && albedo <= 1.0))
        out << "VdbOptions: albedo = " << albedo << " is not in [0, 1]";
    else if (!(g > -1.0 && g < 1.0))
        out << "VdbOptions: g = " << g << " is not in (-1, 1)";
    else if (!(rayleighShare >= 0.0 && rayleighShare <= 1.0))
        out << "VdbOptions: rayleighShare = " << rayleighShare << " is not in [0, 1]";
    else if (!(timeoutSeconds >= 0.0 && timeoutSeconds <= 86400.0))
        out << "VdbOptions: timeoutSeconds = " << timeoutSeconds << " is not in [0, 86400]";
    else if (grid.find('\0') != std::string::npos)
        out << "VdbOptions: grid holds a NUL character";
    return out.str();
}

std::string VdbReport::summary() const
{
    std::ostringstream s;
    s << file << ": grid " << gridName << ", " << activeVoxels << " active voxels in [" << indexMin[0] << ", "
      << indexMin[1] << ", " << indexMin[2] << "]-[" << indexMax[0] << ", " << indexMax[1] << ", "
      << indexMax[2] << "], voxel " << voxelSize << " units, max density " << maxDensity << "; "
      << negativeValues << " negative and " << nonFiniteValues << " non-finite densities taken as 0";
    return s.str();
}

namespace
{
/** The reader program: $OSGCLOUDS_VDB_READER, else where it is installed beside the library. */
std::string readerProgram(std::string& error)
{
    if (const char* env = std::getenv("OSGCLOUDS_VDB_READER"))
        if (*env)
        {
            if (::access(env, X_OK) != 0)
                error = std::string("the OpenVDB reader program OSGCLOUDS_VDB_READER=") + env +
                        " is not executable";
            return env;
        }
    const std::string libraryDir = directoryOfThisLibrary();
    if (libraryDir.empty())
    {
        error = "the directory of libosgCloudsReaders is unknown, so is the OpenVDB reader program's (set "
                "OSGCLOUDS_VDB_READER to where it is)";
        return std::string();
    }
    const std::string program = libraryDir + "/" + OSGCLOUDS_VDB_READER_FROM_LIB + "/osgclouds_vdb_reader";
    if (::access(program.c_str(), X_OK) != 0)
        error = "the OpenVDB reader program is not installed at " + program +
                " (set OSGCLOUDS_VDB_READER to where it is)";
    return program;
}

/** The line of a failed reader's stderr that says most: a sanitizer's or an error's, else the last. */
std::string tellingLine(const std::string& err)
{
    std::istringstream lines(err);
    std::string line, last, telling;
    while (std::getline(lines, line))
    {
        if (line.find_first_not_of(" \t\r") == std::string::npos)
            continue;
        last = line;
        if (telling.empty() &&
            (line.find("ERROR") != std::string::npos || line.find("error") != std::string::npos))
            telling = line;
    }
    const std::string pick = telling.empty() ? last : telling;
    return pick.size() > 300 ? pick.substr(0, 300) + "..." : pick;
}
} // namespace

namespace
{
osg::ref_ptr<CloudVolume> readVdbChecked(const std::string& path, const VdbOptions& options,
                                         VdbReport& report, std::string& error)
{
    report = VdbReport();
    report.file = path;
    error = options.validate();
    if (!error.empty())
        return nullptr;
    const std::string where = "OpenVDB file " + path + ": ";
    if (path.find('\0') != std::string::npos)
    {
        error = where + "the name holds a NUL character";
        return nullptr;
    }
    const std::string program = readerProgram(error);
    if (!error.empty())
    {
        error = where + error;
        return nullptr;
    }
    VdbGridRequest request;
    request.path = path;
    request.grid = options.grid;
    request.up = options.up;
    request.downsample = options.downsample;
    request.budget = options.memoryBudget ? options.memoryBudget : defaultVolumeBudget();
    // At most the cells the budget allows (4 of kVdbBytesPerCell bytes each) and a header.
    const std::size_t maxAnswer =
        std::size_t(double(request.budget) * 4.0 / kVdbBytesPerCell) + kVdbAnswerHeaderMax;
    ChildResult run = runChild(program, vdbReaderArguments(request), maxAnswer, options.timeoutSeconds);
    if (!run.succeeded())
    {
        const std::string line = tellingLine(run.err);
        error = where + "the OpenVDB reader process " + run.describe(options.timeoutSeconds) +
                " (the file is damaged or hostile, or too big to read in time; this process is unharmed)" +
                (line.empty() ? std::string() : ": " + line);
        return nullptr;
    }
    VdbGrid grid;
    std::string message, decodeError;
    if (!decodeVdbAnswer(run.out, request.budget, grid, message, decodeError))
    {
        error = where + "the OpenVDB reader process's answer is unusable: " + decodeError;
        return nullptr;
    }
    std::string().swap(run.out); // the answer's bytes, no longer needed beside the volume's
    if (!message.empty())
    {
        error = message;
        return nullptr;
    }
    report = grid.report;
    report.file = path;

    const int n = options.downsample;
    const double cell = report.voxelSize * options.metresPerUnit * double(n);
    CloudVolume::Fields f;
    f.grid = VolumeGrid::uniform(
        grid.nx, grid.ny, grid.nz,
        osg::Vec3d(-0.5 * cell * double(grid.nx), -0.5 * cell * double(grid.ny), options.baseAltitude),
        osg::Vec3d(cell, cell, cell));
    // The mean over each block, so the optical depth through it is kept.
    const double scale = options.extinctionScale / (double(n) * double(n) * double(n));
    f.extinction = std::move(grid.density);
    for (float& v : f.extinction)
    {
        const double sigma = scale * double(v);
        if (!(sigma <= double(std::numeric_limits<float>::max())))
        {
            error = where + "a cell's extinction " + std::to_string(sigma) + " 1/m is beyond a float";
            return nullptr;
        }
        v = float(sigma);
    }
    f.albedo.assign(1, float(options.albedo));
    f.lobes = PhaseLobes::rayleighSchlick(optics::schlickKFromG(options.g));
    f.setUniformPhaseWeights({float(options.rayleighShare), float(1.0 - options.rayleighShare)});
    CloudVolume::Report volumeReport;
    osg::ref_ptr<CloudVolume> volume = CloudVolume::create(std::move(f), CloudVolume::REJECT, volumeReport);
    if (!volume)
    {
        error = where + volumeReport.error;
        return nullptr;
    }
    volume->setName(path);
    OSG_NOTICE << LC << report.summary() << std::endl;
    return volume;
}
} // namespace

osg::ref_ptr<CloudVolume> readVdb(const std::string& path, const VdbOptions& options, VdbReport& report,
                                  std::string& error)
{
    try
    {
        return readVdbChecked(path, options, report, error);
    }
    catch (const std::exception& e)
    {
        error = "OpenVDB file " + path + ": cannot read: " + e.what();
    }
    return nullptr;
}

} // namespace osgClouds
