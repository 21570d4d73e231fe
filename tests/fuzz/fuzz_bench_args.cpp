// Fuzz target: the bench's argument readers (values, numbers in ranges, integer lists, sizes,
// phase and sampler specifications, leftovers) on any command line, and its JSON string quoting
// on every word. Words are taken or refused with a UsageError; what is taken is in range.
#include "FuzzSupport.h"

#include "BenchCommon.h"
#include "PhaseSpec.h"

#include <osg/ArgumentParser>

#include <cmath>

namespace
{
void checkQuoted(const std::string& word)
{
    const std::string q = bench::Json::quote(word);
    fuzz::check(q.size() >= 2 && q.front() == '"' && q.back() == '"', "quote: not a JSON string");
    bool escaped = false;
    for (std::size_t i = 1; i + 1 < q.size(); ++i)
    {
        const unsigned char c = static_cast<unsigned char>(q[i]);
        fuzz::check(c >= 0x20, "quote: a raw control character");
        if (escaped)
            escaped = false;
        else if (c == '\\')
            escaped = true;
        else
            fuzz::check(c != '"', "quote: an unescaped quote inside");
    }
    fuzz::check(!escaped, "quote: ends in an escape");
}
} // namespace

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::vector<std::string> words = fuzz::words(data, size);
    for (const std::string& w : words)
        checkQuoted(w);
    fuzz::CommandLine line("osgclouds_bench", words);
    osg::ArgumentParser args(&line.argc(), line.argv());
    try
    {
        std::string value;
        bench::readValue(args, "--value", value);
        const double n = bench::readNumber(args, "--number", 0.5);
        fuzz::check(std::isfinite(n), "readNumber: not finite");
        const double r = bench::readNumber(args, "--ranged", 0.5, -1.0, 1.0, "a note");
        fuzz::check(r >= -1.0 && r <= 1.0, "readNumber: outside its range");
        const long long i = bench::readInteger(args, "--integer", 3, -5, 1000);
        fuzz::check(i >= -5 && i <= 1000, "readInteger: outside its range");
        for (int v : bench::readIntegerList(args, "--list", {1, 2}, 1, 256))
            fuzz::check(v >= 1 && v <= 256, "readIntegerList: outside its range");
        if (bench::readValue(args, "--size", value))
        {
            int w = 0, h = 0;
            bench::parseSize("--size", value, w, h);
            fuzz::check(w >= 1 && w <= 2048 && h >= 1 && h <= 2048, "parseSize: outside its range");
        }
        if (bench::readValue(args, "--numbers", value))
            for (double v : bench::parseNumberList("--numbers", value))
                fuzz::check(std::isfinite(v), "parseNumberList: not finite");
        const bench::PhaseSpec phase = bench::readPhaseSpec(args, "schlick");
        fuzz::check(!phase.text.empty(), "readPhaseSpec: no text");
        const bench::SamplerSpec sampler = bench::readSamplerSpec(args, phase);
        fuzz::check(!sampler.text.empty(), "readSamplerSpec: no text");
        bench::rejectLeftovers(args);
    }
    catch (const bench::UsageError& e)
    {
        fuzz::check(std::string(e.what()).size() > 0, "an empty usage error");
    }
    return 0;
}
