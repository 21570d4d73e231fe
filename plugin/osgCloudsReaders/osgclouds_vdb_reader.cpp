/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// osgclouds_vdb_reader: the process in which readVdb() has OpenVDB parse a .vdb file (VdbGrid.h).
// Run by the readers' library, not by hand: its arguments are the request readVdb() builds
// (vdbReaderArguments); it writes the answer (a grid, or an error) on stdout and exits 0. A crash
// in OpenVDB ends this process alone, and readVdb() reports how it ended.
#include "VdbGrid.h"

#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <iostream>
#include <string>

namespace
{
bool parseNumber(const char* text, unsigned long long max, unsigned long long& value)
{
    if (!*text || *text == '-')
        return false;
    char* end = nullptr;
    errno = 0;
    value = std::strtoull(text, &end, 10);
    return errno == 0 && *end == '\0' && value <= max;
}

// The answer's own descriptor: stdout as it was given, before anything else could write to it.
int answerFd = -1;

int answer(const std::string& bytes)
{
    std::size_t done = 0;
    while (done < bytes.size())
    {
        const ssize_t n = ::write(answerFd, bytes.data() + done, bytes.size() - done);
        if (n < 0 && errno == EINTR)
            continue;
        if (n <= 0)
            return 1;
        done += std::size_t(n);
    }
    return 0;
}
} // namespace

int main(int argc, char** argv)
{
    using namespace osgClouds;
    // stdout is the answer's alone: what OpenVDB or anything under it prints goes to stderr.
    answerFd = ::dup(1);
    if (answerFd < 0 || ::dup2(2, 1) < 0)
        return 3;
    if (argc != 7 || std::strcmp(argv[1], kVdbReaderProtocol) != 0)
    {
        std::cerr
            << "osgclouds_vdb_reader reads a .vdb file for osgClouds::readVdb(), which runs it; it is not a "
               "command to run by hand (use osgclouds_bench info FILE.vdb)"
            << std::endl;
        return 2;
    }
    VdbGridRequest request;
    request.path = argv[2];
    request.grid = argv[3];
    unsigned long long downsample = 0, budget = 0;
    const bool upOk = (argv[4][0] == 'y' || argv[4][0] == 'z') && argv[4][1] == '\0';
    if (!upOk || !parseNumber(argv[5], 64, downsample) || downsample < 1 ||
        !parseNumber(argv[6], ~0ull, budget))
        return answer(encodeVdbError("osgclouds_vdb_reader: a bad request (up axis, downsample or budget)"));
    request.up = argv[4][0];
    request.downsample = int(downsample);
    request.budget = budget;
    VdbGrid grid;
    const std::string error = readVdbGrid(request, grid);
    return answer(error.empty() ? encodeVdbGrid(grid) : encodeVdbError(error));
}
