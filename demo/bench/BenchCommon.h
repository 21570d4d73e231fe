// Shared pieces of the bench's subcommands (the command line itself: demo/common/CommandLine.h).
#ifndef OSGCLOUDS_BENCH_COMMON_H
#define OSGCLOUDS_BENCH_COMMON_H

#include <osgClouds/CloudVolume>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include "CommandLine.h"

#include <osg/ArgumentParser>
#include <osg/Vec3d>
#include <osg/ref_ptr>

#include <stdexcept>
#include <string>
#include <vector>

namespace bench
{

// The command line's helpers and the JSON writer, shared with the demo.
using cli::joined;
using cli::Json;
using cli::parseInteger;
using cli::parseNumber;
using cli::parseNumberList;
using cli::parseSize;
using cli::rangeChecked;
using cli::readInteger;
using cli::readIntegerList;
using cli::readNumber;
using cli::readValue;
using cli::rejectLeftovers;
using cli::splitList;
using cli::UsageError;

/** Unit direction toward a sun elevationDeg above the horizon at azimuthDeg (0 = +x, 90 = +y). */
osg::Vec3d sunDirection(double elevationDeg, double azimuthDeg);

/** Throws std::runtime_error "<flag>: '<path>' is not writable (<reason>)" unless a file can be
 *  written at path (an existing one is left as it was, a new one removed again): checked before
 *  the work whose result goes there. */
void requireWritable(const std::string& flag, const std::string& path);

} // namespace bench

#endif
