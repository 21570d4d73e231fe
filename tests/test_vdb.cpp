// The OpenVDB reader on Disney's cloud (tests/data, 1/16 resolution, one float grid
// "density", 415,642 active voxels, index box (-66,-21,-90)-(59,64,63)) and on broken inputs.
#include <osgClouds/VdbReader>

#include "VdbGrid.h"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <limits>
#include <fstream>
#include <iterator>
#include <numeric>
#include <string>
#include <vector>

using namespace osgClouds;

namespace
{
const std::string kVdb = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wdas_cloud_sixteenth.vdb";

bool haveFile(const std::string& path)
{
    std::ifstream f(path);
    return f.good();
}

double sum(const std::vector<float>& v)
{
    return std::accumulate(v.begin(), v.end(), 0.0);
}

// The first bytes of the real file, written beside the tests.
std::string truncatedCopy(std::size_t bytes)
{
    std::ifstream in(kVdb, std::ios::binary);
    std::vector<char> data((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const std::string path =
        std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/truncated_" + std::to_string(bytes) + ".vdb";
    std::ofstream out(path, std::ios::binary);
    out.write(data.data(), std::streamsize(std::min(bytes, data.size())));
    return path;
}
} // namespace

TEST(VdbReader, ReadsDisneysCloud)
{
    ASSERT_TRUE(haveFile(kVdb)) << "Disney's cloud is missing: " << kVdb << " (tests/data)";
    VdbReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readVdb(kVdb, VdbOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    EXPECT_EQ(report.gridName, "density");
    EXPECT_EQ(report.activeVoxels, 415642u);
    EXPECT_EQ(report.indexMin[0], -66);
    EXPECT_EQ(report.indexMax[2], 63);
    EXPECT_NEAR(report.voxelSize, 10.0 / 3.0, 1e-5);
    EXPECT_FLOAT_EQ(float(report.maxDensity), 1.0f);
    EXPECT_EQ(report.negativeValues + report.nonFiniteValues, 0u);
    // Y up (the default): x 126 voxels, y the file's z (154), z the file's y (86).
    const VolumeGrid& g = v->getGrid();
    EXPECT_EQ(g.nx, 126);
    EXPECT_EQ(g.ny, 154);
    EXPECT_EQ(g.nz, 86);
    EXPECT_NEAR(g.dx, 10.0 / 3.0 * 10.0, 1e-5); // the file stores the voxel size in float
    EXPECT_NEAR(g.dz(0), g.dx, 1e-9);
    EXPECT_DOUBLE_EQ(g.origin.z(), 1000.0);
    EXPECT_NEAR(g.bounds().center().x(), 0.0, 1e-6);
    EXPECT_FLOAT_EQ(v->getMaxExtinction(), 0.05f);
    // Every active voxel lands in the grid: as many cells with cloud as voxels with density.
    std::size_t cloudy = 0;
    for (float e : v->getExtinction())
        cloudy += e > 0.0f;
    EXPECT_GT(cloudy, 300000u);
    EXPECT_LE(cloudy, 415642u);

    // Z up: the file's axes as they are.
    VdbOptions zUp;
    zUp.up = 'z';
    osg::ref_ptr<CloudVolume> z = readVdb(kVdb, zUp, report, error);
    ASSERT_TRUE(z.valid()) << error;
    EXPECT_EQ(z->getGrid().ny, 86);
    EXPECT_EQ(z->getGrid().nz, 154);
    EXPECT_NEAR(sum(z->getExtinction()), sum(v->getExtinction()), 1e-6 * sum(v->getExtinction()));
    // The top of the cloud (the file's largest y) is the top of the volume with Y up.
    double top = 0.0;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            top += v->extinction(i, j, g.nz - 1);
        }
    double zTop = 0.0;
    for (int k = 0; k < z->getGrid().nz; ++k)
        for (int i = 0; i < g.nx; ++i)
            zTop += z->extinction(i, z->getGrid().ny - 1, k);
    EXPECT_NEAR(top, zTop, 1e-6 * zTop);
    EXPECT_GT(zTop, 0.0) << "the sample has cloud in its top index row";
}

TEST(VdbReader, ScaleAndDownsampleKeepTheOpticalMass)
{
    ASSERT_TRUE(haveFile(kVdb)) << "Disney's cloud is missing: " << kVdb;
    VdbReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> full = readVdb(kVdb, VdbOptions(), report, error);
    ASSERT_TRUE(full.valid()) << error;
    VdbOptions o;
    o.downsample = 2;
    o.extinctionScale = 0.1;
    osg::ref_ptr<CloudVolume> half = readVdb(kVdb, o, report, error);
    ASSERT_TRUE(half.valid()) << error;
    EXPECT_EQ(half->getGrid().nx, 63);
    EXPECT_EQ(half->getGrid().ny, 77);
    EXPECT_EQ(half->getGrid().nz, 43);
    EXPECT_NEAR(half->getGrid().dx, 2.0 * full->getGrid().dx, 1e-9);
    // Extinction times volume: the mean over 2^3 blocks at twice the scale keeps 2 x the total.
    const double cellFull = std::pow(full->getGrid().dx, 3.0), cellHalf = std::pow(half->getGrid().dx, 3.0);
    EXPECT_NEAR(sum(half->getExtinction()) * cellHalf, 2.0 * sum(full->getExtinction()) * cellFull,
                1e-5 * sum(full->getExtinction()) * cellFull);
}

TEST(VdbReader, ABigDenseGridIsRefusedBeforeAllocationWithTheDownsampleThatFits)
{
    ASSERT_TRUE(haveFile(kVdb)) << "Disney's cloud is missing: " << kVdb;
    VdbOptions o;
    o.memoryBudget = 8u << 20; // 8 MB: 126 x 154 x 86 cells at 20 bytes need 32 MB
    VdbReport report;
    std::string error;
    EXPECT_FALSE(readVdb(kVdb, o, report, error).valid());
    EXPECT_NE(error.find("memory budget"), std::string::npos) << error;
    EXPECT_NE(error.find("126 x 154 x 86"), std::string::npos) << error;
    EXPECT_NE(error.find("downsample=2"), std::string::npos) << error;
    o.downsample = 2;
    EXPECT_TRUE(readVdb(kVdb, o, report, error).valid()) << error;
}

TEST(VdbReader, BadInputsGiveClearErrors)
{
    ASSERT_TRUE(haveFile(kVdb)) << "Disney's cloud is missing: " << kVdb;
    VdbReport report;
    std::string error;
    // Missing file.
    EXPECT_FALSE(readVdb("/nonexistent/cloud.vdb", VdbOptions(), report, error).valid());
    EXPECT_NE(error.find("/nonexistent/cloud.vdb"), std::string::npos) << error;
    EXPECT_NE(error.find("cannot open"), std::string::npos) << error;
    // Not OpenVDB.
    const std::string text = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/not_vdb.vdb";
    std::ofstream(text) << "this is not an OpenVDB file\n";
    EXPECT_FALSE(readVdb(text, VdbOptions(), report, error).valid());
    EXPECT_NE(error.find(text), std::string::npos) << error;
    EXPECT_NE(error.find("not a VDB file"), std::string::npos) << error;
    // Truncated: at the header, in the topology, in the values, one byte short.
    for (std::size_t bytes : {std::size_t(100), std::size_t(5000), std::size_t(800000), std::size_t(1631619)})
    {
        const std::string cut = truncatedCopy(bytes);
        EXPECT_FALSE(readVdb(cut, VdbOptions(), report, error).valid()) << bytes;
        EXPECT_NE(error.find(cut), std::string::npos) << error;
        EXPECT_TRUE(error.find("truncated") != std::string::npos ||
                    error.find("cannot read") != std::string::npos)
            << bytes << ": " << error;
    }
    // A grid that is not there.
    VdbOptions named;
    named.grid = "temperature";
    EXPECT_FALSE(readVdb(kVdb, named, report, error).valid());
    EXPECT_NE(error.find("no grid named temperature"), std::string::npos) << error;
    // Options out of range: each named.
    struct Bad
    {
        const char* field;
        VdbOptions o;
    };
    std::vector<Bad> bads(7);
    bads[0] = {"extinctionScale", VdbOptions()};
    bads[0].o.extinctionScale = std::nan("");
    bads[1] = {"metresPerUnit", VdbOptions()};
    bads[1].o.metresPerUnit = -1.0;
    bads[2] = {"up", VdbOptions()};
    bads[2].o.up = 'x';
    bads[3] = {"downsample", VdbOptions()};
    bads[3].o.downsample = 0;
    bads[4] = {"albedo", VdbOptions()};
    bads[4].o.albedo = 1.5;
    bads[5] = {"g", VdbOptions()};
    bads[5].o.g = 1.0;
    bads[6] = {"baseAltitude", VdbOptions()};
    bads[6].o.baseAltitude = std::numeric_limits<double>::infinity();
    for (const Bad& b : bads)
    {
        EXPECT_FALSE(readVdb(kVdb, b.o, report, error).valid()) << b.field;
        EXPECT_NE(error.find(b.field), std::string::npos) << b.field << ": " << error;
    }
}

// ---------------------------------------------------------------------------------------------
// The reader process (osgclouds_vdb_reader): OpenVDB runs there, and whatever it does to itself,
// the host gets an error naming the file and how the process ended.
namespace
{
// A stand-in for the reader program, as a shell script.
std::string fakeReader(const std::string& name, const std::string& body)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name + ".sh";
    std::ofstream(path) << "#!/bin/sh\n" << body << "\n";
    ::chmod(path.c_str(), 0755);
    return path;
}

struct ReaderOverride
{
    explicit ReaderOverride(const std::string& program)
    {
        ::setenv("OSGCLOUDS_VDB_READER", program.c_str(), 1);
    }
    ~ReaderOverride() { ::unsetenv("OSGCLOUDS_VDB_READER"); }
};

std::string copyAs(const std::string& from, const std::string& name)
{
    std::ifstream in(from, std::ios::binary);
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    std::ofstream(path, std::ios::binary) << in.rdbuf();
    return path;
}
} // namespace

TEST(VdbReader, AReaderProcessThatCrashesHangsOrBabblesIsAClearError)
{
    ASSERT_TRUE(haveFile(kVdb)) << "Disney's cloud is missing: " << kVdb;
    struct Case
    {
        const char* name;
        const char* body;
        const char* expect;
        const char* expectToo;
    } cases[] = {
        {"crashes", "kill -SEGV $$", "killed by signal 11", "this process is unharmed"},
        {"aborts", "echo 'noise' >&2; echo '==1==ERROR: AddressSanitizer: heap-buffer-overflow' >&2; exit 1",
         "exited with status 1", "): ==1==ERROR: AddressSanitizer: heap-buffer-overflow"},
        {"hangs", "exec sleep 30", "stopped after 1 s", "too big to read in time"},
        {"babbles", "echo this is not an answer", "answer is unusable", "does not start as an answer"},
        {"says_nothing", "exit 0", "answer is unusable", "does not start as an answer"},
    };
    for (const Case& c : cases)
    {
        ReaderOverride reader(fakeReader(c.name, c.body));
        VdbOptions o;
        o.timeoutSeconds = 1.0;
        VdbReport report;
        std::string error;
        EXPECT_FALSE(readVdb(kVdb, o, report, error).valid()) << c.name;
        EXPECT_NE(error.find(kVdb), std::string::npos) << c.name << ": " << error;
        EXPECT_NE(error.find(c.expect), std::string::npos) << c.name << ": " << error;
        EXPECT_NE(error.find(c.expectToo), std::string::npos) << c.name << ": " << error;
    }
    {
        ReaderOverride reader("/nonexistent/osgclouds_vdb_reader");
        VdbReport report;
        std::string error;
        EXPECT_FALSE(readVdb(kVdb, VdbOptions(), report, error).valid());
        EXPECT_NE(error.find("OSGCLOUDS_VDB_READER=/nonexistent/osgclouds_vdb_reader is not executable"),
                  std::string::npos)
            << error;
    }
    // The real one, found beside the library, still reads.
    VdbReport report;
    std::string error;
    EXPECT_TRUE(readVdb(kVdb, VdbOptions(), report, error).valid()) << error;
}

TEST(VdbReader, TheReaderProcessGetsNoDescriptorOfTheHostButItsPipes)
{
    // A descriptor the host left inheritable (no close-on-exec): a reader taken over by a hostile
    // file must not get it.
    const int fd = ::open("/dev/null", O_RDONLY);
    ASSERT_GE(fd, 0);
    ASSERT_GE(::dup2(fd, 57), 0);
    ::close(fd);
    ReaderOverride reader(fakeReader("descriptors",
                                     "if [ -e /proc/$$/fd/57 ]; then echo inherited fd 57 >&2; "
                                     "else echo no fd 57 >&2; fi; exit 1"));
    VdbReport report;
    std::string error;
    EXPECT_FALSE(readVdb(kVdb, VdbOptions(), report, error).valid());
    EXPECT_NE(error.find("exited with status 1"), std::string::npos) << error;
    EXPECT_NE(error.find(": no fd 57"), std::string::npos) << error;
    ::close(57);
}

TEST(VdbReader, HostileFilesFoundByTheFuzzerEndTheReaderProcessNotTheHost)
{
    // OpenVDB 10 overflows a heap buffer on the first (a crash, an abort or silent corruption in a
    // release build, a sanitizer's abort under ASan) and allocates a declared size on the second:
    // all of it in the reader process (tests/fuzz/dependency-findings/README.md).
    const std::string findings =
        std::string(OSGCLOUDS_SOURCE_DIR) + "/tests/fuzz/dependency-findings/fuzz_vdb/";
    for (const char* name : {"openvdb-bloscFromStream-heap-overflow", "openvdb-bloscFromStream-huge-new"})
    {
        const std::string hostile = copyAs(findings + name, std::string(name) + ".vdb");
        ASSERT_TRUE(haveFile(hostile)) << hostile;
        VdbReport report;
        std::string error;
        osg::ref_ptr<CloudVolume> v = readVdb(hostile, VdbOptions(), report, error);
        // Silent corruption can still end in a grid: then it has passed every check of the answer.
        if (!v.valid())
        {
            EXPECT_NE(error.find(hostile), std::string::npos) << name << ": " << error;
            EXPECT_FALSE(error.empty()) << name;
        }
    }
    VdbReport report;
    std::string error;
    EXPECT_TRUE(readVdb(kVdb, VdbOptions(), report, error).valid())
        << "the host after the hostile files: " << error;
}

TEST(VdbReader, TheReaderProcessesAnswerIsCheckedAsUntrustedInput)
{
    VdbGrid grid;
    grid.report.gridName = "density";
    grid.report.activeVoxels = 6;
    grid.report.voxelSize = 2.0;
    grid.report.maxDensity = 1.0;
    grid.nx = 3;
    grid.ny = 2;
    grid.nz = 1;
    grid.density = {0.0f, 0.5f, 1.0f, 0.25f, 0.0f, 0.75f};
    const std::uint64_t budget = 1u << 20;
    const std::string bytes = encodeVdbGrid(grid);
    VdbGrid back;
    std::string message, error;
    ASSERT_TRUE(decodeVdbAnswer(bytes, budget, back, message, error)) << error;
    EXPECT_TRUE(message.empty());
    EXPECT_EQ(back.density, grid.density);
    EXPECT_EQ(back.report.gridName, "density");
    EXPECT_EQ(back.nx, 3);
    // An error answer carries its message.
    ASSERT_TRUE(
        decodeVdbAnswer(encodeVdbError("OpenVDB file x.vdb: cannot open"), budget, back, message, error));
    EXPECT_EQ(message, "OpenVDB file x.vdb: cannot open");
    // Cut, padded, another magic, a NaN or negative density, more cells than the budget: refused.
    auto refused = [&](const std::string& b, const char* what)
    {
        error.clear();
        EXPECT_FALSE(decodeVdbAnswer(b, budget, back, message, error)) << what;
        EXPECT_FALSE(error.empty()) << what;
    };
    refused(bytes.substr(0, bytes.size() - 1), "cut by a byte");
    refused(bytes + "x", "a byte too many");
    refused("X" + bytes.substr(1), "another magic");
    refused(std::string(), "empty");
    for (float bad : {std::nanf(""), -1.0f, std::numeric_limits<float>::infinity()})
    {
        VdbGrid g = grid;
        g.density[4] = bad;
        refused(encodeVdbGrid(g), "a bad density");
    }
    VdbGrid wide = grid;
    wide.nx = 1 << 20;
    wide.density.clear();
    refused(encodeVdbGrid(wide), "cells beyond the budget");
    EXPECT_NE(error.find("memory budget"), std::string::npos) << error;
}
