// The command line of the demo and the bench, one helper for both: strict reading of flags and
// their values (osg::ArgumentParser underneath; every bad value a UsageError naming its flag), and
// the small JSON writer of their machine-readable output.
#ifndef OSGCLOUDS_COMMAND_LINE_H
#define OSGCLOUDS_COMMAND_LINE_H

#include <osg/ArgumentParser>

#include <stdexcept>
#include <string>
#include <vector>

namespace cli
{

/** A bad command line: the program prints "<program>: <what>" and exits with status 2. */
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
/** An image size WxH, each side in [lo, hi]; throws UsageError naming flag otherwise. */
void parseSize(const std::string& flag, const std::string& text, int& width, int& height, int lo = 1,
               int hi = 2048);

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

/** Throws UsageError for an error a parser of OSG's reported in args (osgViewer::Viewer's), then
 *  for anything left on the command line after the known options. */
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

} // namespace cli

#endif
