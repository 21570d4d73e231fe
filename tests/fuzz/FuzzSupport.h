// What the fuzz targets share: the input as a file (the readers take paths), the input as a
// command line, and a check that stops the process (a crash for libFuzzer, a failure for the
// replay driver) when a result breaks the readers' contract.
#ifndef OSGCLOUDS_FUZZ_SUPPORT_H
#define OSGCLOUDS_FUZZ_SUPPORT_H

#include <cstddef>
#include <cstdint>
#include <string>
#include <vector>

namespace osgClouds
{
class CloudVolume;
}

namespace fuzz
{
/** Writes data to a file of this process (in $TMPDIR, or /tmp) with the given suffix and returns
 *  its path; the same path every call, overwritten. */
std::string writeInput(const std::uint8_t* data, std::size_t size, const std::string& suffix);

/** The input as command-line words: split at NUL, newline, tab and space; at most maxWords. */
std::vector<std::string> words(const std::uint8_t* data, std::size_t size, std::size_t maxWords = 64);

/** A program name and words as the argc/argv an osg::ArgumentParser takes (which removes what it
 *  reads from them). */
class CommandLine
{
public:
    CommandLine(const std::string& program, const std::vector<std::string>& words);
    int& argc() { return _argc; }
    char** argv() { return _argv.data(); }

private:
    std::vector<std::string> _storage;
    std::vector<char*> _argv;
    int _argc = 0;
};

/** Checks what every volume a reader returns must be: a valid grid and lobes, one finite value per
 *  cell of each field, extinction >= 0, albedo in [0, 1], weights >= 0, the maximum the largest
 *  extinction. what names the volume in a failure. */
void checkVolume(const osgClouds::CloudVolume& volume, const std::string& what);

/** Quietens OSG (its notices would flood the fuzzer's output); once per process. */
void quietOsg();

/** Prints what broke and aborts. */
[[noreturn]] void fail(const std::string& what);
inline void check(bool ok, const std::string& what)
{
    if (!ok)
        fail(what);
}
} // namespace fuzz

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size);

#endif
