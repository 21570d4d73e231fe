// Fuzz target: the OpenVDB reader's two ends on any bytes. OpenVDB's parse of them as a .vdb file
// (what the reader process runs; at full resolution and downsampled) either gives a grid whose
// answer decodes back to the same cells, or fails with an error; and the bytes taken as the
// reader process's answer (what readVdb() decodes) decode or are refused with an error.
#include "FuzzSupport.h"

#include "VdbGrid.h"

#include <cmath>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::string path = fuzz::writeInput(data, size, ".vdb");
    const std::uint64_t budget = 64u << 20;
    for (int downsample : {1, 3})
    {
        osgClouds::VdbGridRequest request;
        request.path = path;
        request.downsample = downsample;
        request.budget = budget;
        osgClouds::VdbGrid grid;
        const std::string error = osgClouds::readVdbGrid(request, grid);
        const std::string what = "readVdbGrid downsample " + std::to_string(downsample);
        if (!error.empty())
            continue;
        fuzz::check(grid.density.size() == std::size_t(grid.nx) * std::size_t(grid.ny) * std::size_t(grid.nz),
                    what + " gave a grid whose cells do not match its size");
        for (float v : grid.density)
            fuzz::check(std::isfinite(v) && v >= 0.0f, what + " gave a negative or non-finite density");
        osgClouds::VdbGrid back;
        std::string message, decodeError;
        fuzz::check(
            osgClouds::decodeVdbAnswer(osgClouds::encodeVdbGrid(grid), budget, back, message, decodeError) &&
                back.density == grid.density && message.empty(),
            what + "'s answer does not decode to itself: " + decodeError);
    }
    osgClouds::VdbGrid grid;
    std::string message, decodeError;
    const std::string bytes(reinterpret_cast<const char*>(data), size);
    if (!osgClouds::decodeVdbAnswer(bytes, budget, grid, message, decodeError))
        fuzz::check(!decodeError.empty(), "decodeVdbAnswer refused bytes without an error");
    return 0;
}
