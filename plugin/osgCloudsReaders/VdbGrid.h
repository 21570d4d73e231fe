// The OpenVDB side of the OpenVDB reader (private to the readers): a float grid of a .vdb file
// as dense summed densities, and the bytes that carry it from the reader process
// (osgclouds_vdb_reader) to readVdb() in the host.
//
// OpenVDB parses the file in that process alone: a file can corrupt memory inside OpenVDB 10
// (tests/fuzz/dependency-findings), which no check of ours can prevent, so none of its code runs
// in the host. What comes back is checked here as untrusted input too: sizes against the memory
// budget and the byte count, every density finite and not negative.
#ifndef OSGCLOUDS_VDBGRID_H
#define OSGCLOUDS_VDBGRID_H

#include <osgClouds/VdbReader>

#include <cstdint>
#include <string>
#include <vector>

namespace osgClouds
{

/** Bytes per dense cell while a volume is read: extinction and albedo (4 each), two lobe weights
 *  (8), and CloudVolume::create()'s validation copy of the extinction. */
const double kVdbBytesPerCell = 20.0;

/** A float grid as the volume's dense cells: the densities of the file's voxels summed over each
 *  block of downsample^3 (negative and non-finite ones left out and counted in report). */
struct VdbGrid
{
    VdbReport report;
    int nx = 0, ny = 0, nz = 0;
    /** Per cell, x fastest, z up. */
    std::vector<float> density;
};

/** What the reader process is asked: options.grid, .up, .downsample; budget in bytes. */
struct VdbGridRequest
{
    std::string path;
    std::string grid;
    char up = 'y';
    int downsample = 1;
    std::uint64_t budget = 0;
};

/** Reads the grid with OpenVDB (in the reader process, or a fuzz target). Empty on success,
 *  otherwise the error, naming the file and what is wrong; never throws. */
std::string readVdbGrid(const VdbGridRequest& request, VdbGrid& out);

/** The budget's error for a dense grid of nx x ny x nz cells, with the smallest downsample that
 *  would fit (dims given at downsample 1 as fx, fy, fz), empty when it fits. */
std::string checkVdbGridBudget(const std::string& what, std::uint64_t fx, std::uint64_t fy, std::uint64_t fz,
                               int downsample, std::uint64_t budget);

/** The reader process's answer: a grid, or an error message. A text in it (the grid's name, the
 *  message) holds at most kVdbMaxText bytes; its header and texts take at most
 *  kVdbAnswerHeaderMax bytes, its cells 4 bytes each. */
const std::uint32_t kVdbMaxText = 65536;
const std::size_t kVdbAnswerHeaderMax = 2 * std::size_t(kVdbMaxText) + 1024;
std::string encodeVdbGrid(const VdbGrid& grid);
std::string encodeVdbError(const std::string& message);
/** Decodes the reader process's bytes: true with grid filled (or message set, for an answer that
 *  is an error), false with error set when the bytes are not a whole, consistent answer. */
bool decodeVdbAnswer(const std::string& bytes, std::uint64_t budget, VdbGrid& grid, std::string& message,
                     std::string& error);

/** The reader process's arguments for a request: argv[1] is kVdbReaderProtocol, then the path,
 *  the grid, the up axis, the downsample and the budget (osgclouds_vdb_reader.cpp parses them). */
const char* const kVdbReaderProtocol = "--osgclouds-vdb-reader-1";
std::vector<std::string> vdbReaderArguments(const VdbGridRequest& request);

} // namespace osgClouds

#endif
