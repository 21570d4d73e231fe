// Shared pieces of the bench's subcommands: strict argument reading and a small JSON writer.
#ifndef OSGCLOUDS_BENCH_COMMON_H
#define OSGCLOUDS_BENCH_COMMON_H

#include <osgClouds/CloudVolume>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <osg/ArgumentParser>
#include <osg/Vec3d>
#include <osg/ref_ptr>

#include <stdexcept>
#include <string>
#include <vector>

namespace bench
{

/** A bad command line: main() prints "osgclouds_bench: <what>" and exits with status 2. */
struct UsageError : std::runtime_error
{
    using std::runtime_error::runtime_error;
};

/** Reads the value after flag (which may start with '-', e.g. a negative number) and removes
 *  both; false when flag is absent. Throws UsageError when the flag has no value. */
bool readValue(osg::ArgumentParser& args, const std::string& flag, std::string& value);

/** A finite number; throws UsageError naming flag otherwise. */
double parseNumber(const std::string& flag, const std::string& text);
/** An integer in [lo, hi]; throws UsageError naming flag otherwise. */
long long parseInteger(const std::string& flag, const std::string& text, long long lo, long long hi);
/** A comma-separated list of finite numbers. */
std::vector<double> parseNumberList(const std::string& flag, const std::string& text);
/** An image size WxH, each side in [1, 2048]; throws UsageError naming flag otherwise. */
void parseSize(const std::string& flag, const std::string& text, int& width, int& height);

/** The comma-separated items of text, in order (a trailing comma adds no empty item). */
std::vector<std::string> splitList(const std::string& text);

/** The items joined by ", " (a list in a message). */
std::string joined(const std::vector<std::string>& items);

/** The number after flag (parseNumber), or fallback when flag is absent. */
double readNumber(osg::ArgumentParser& args, const std::string& flag, double fallback);
/** As readNumber(args, flag, fallback), and a given value must lie in [lo, hi], else UsageError
 *  "<flag> = <value> is outside [<lo>, <hi>]", then " (<note>)" when note is not empty (numbers
 *  as Json::number). The fallback is returned unchecked. */
double readNumber(osg::ArgumentParser& args, const std::string& flag, double fallback, double lo, double hi,
                  const std::string& note = "");
/** v when it lies in [lo, hi], else readNumber's UsageError. */
double rangeChecked(const std::string& flag, double v, double lo, double hi, const std::string& note = "");
/** The integer after flag, in [lo, hi] (parseInteger), or fallback when flag is absent. */
long long readInteger(osg::ArgumentParser& args, const std::string& flag, long long fallback, long long lo,
                      long long hi);
/** The comma-separated integers after flag (splitList), each in [lo, hi] (parseInteger), or
 *  fallback when flag is absent. */
std::vector<int> readIntegerList(osg::ArgumentParser& args, const std::string& flag,
                                 std::vector<int> fallback, int lo, int hi);

/** Unit direction toward a sun elevationDeg above the horizon at azimuthDeg (0 = +x, 90 = +y). */
osg::Vec3d sunDirection(double elevationDeg, double azimuthDeg);

/** Throws std::runtime_error "<flag>: '<path>' is not writable (<reason>)" unless a file can be
 *  written at path (an existing one is left as it was, a new one removed again): checked before
 *  the work whose result goes there. */
void requireWritable(const std::string& flag, const std::string& path);

/** Throws UsageError for anything left on the command line after the known options. */
void rejectLeftovers(osg::ArgumentParser& args);

/** A JSON object written in order, for one-line machine-readable output. */
class Json
{
public:
    Json& field(const std::string& key, double v);
    Json& field(const std::string& key, long long v);
    Json& field(const std::string& key, int v) { return field(key, (long long)v); }
    Json& field(const std::string& key, bool v);
    Json& field(const std::string& key, const std::string& v);
    Json& field(const std::string& key, const char* v) { return field(key, std::string(v)); }
    Json& field(const std::string& key, const std::vector<double>& v);
    Json& field(const std::string& key, const std::vector<long long>& v);
    Json& field(const std::string& key, const Json& object);
    Json& field(const std::string& key, const std::vector<Json>& objects);
    Json& null(const std::string& key);
    std::string str() const { return "{" + _body + "}"; }

    static std::string number(double v);
    static std::string quote(const std::string& s);

private:
    Json& raw(const std::string& key, const std::string& value);
    std::string _body;
};

} // namespace bench

#endif
