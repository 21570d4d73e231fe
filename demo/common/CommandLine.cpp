#include "CommandLine.h"

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

namespace cli
{

bool readValue(osg::ArgumentParser& args, const std::string& flag, std::string& value)
{
    int pos = args.find(flag);
    if (pos < 0)
        return false;
    if (pos + 1 >= args.argc())
        throw UsageError(flag + " needs a value");
    value = args[pos + 1];
    args.remove(pos, 2);
    if (args.find(flag) >= 0)
        throw UsageError(flag + " given more than once");
    return true;
}

double parseNumber(const std::string& flag, const std::string& text)
{
    char* end = nullptr;
    errno = 0;
    double v = std::strtod(text.c_str(), &end);
    if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE || !std::isfinite(v))
        throw UsageError(flag + ": '" + text + "' is not a finite number");
    return v;
}

long long parseInteger(const std::string& flag, const std::string& text, long long lo, long long hi)
{
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(text.c_str(), &end, 10);
    if (text.empty() || end != text.c_str() + text.size() || errno == ERANGE)
        throw UsageError(flag + ": '" + text + "' is not an integer");
    if (v < lo || v > hi)
        throw UsageError(flag + ": " + text + " is outside [" + std::to_string(lo) + ", " +
                         std::to_string(hi) + "]");
    return v;
}

std::vector<double> parseNumberList(const std::string& flag, const std::string& text)
{
    std::vector<double> out;
    for (const std::string& item : splitList(text))
        out.push_back(parseNumber(flag, item));
    if (!text.empty() && text.back() == ',')
        throw UsageError(flag + ": '" + text + "' ends with a comma");
    return out;
}

void parseSize(const std::string& flag, const std::string& text, int& width, int& height, int lo, int hi)
{
    const std::size_t x = text.find('x');
    if (x == std::string::npos)
        throw UsageError(flag + ": '" + text + "' is not WxH (e.g. 96x64)");
    width = int(parseInteger(flag, text.substr(0, x), lo, hi));
    height = int(parseInteger(flag, text.substr(x + 1), lo, hi));
}

std::string joined(const std::vector<std::string>& items)
{
    std::string s;
    for (const std::string& i : items)
        s += (s.empty() ? "" : ", ") + i;
    return s;
}

std::vector<std::string> splitList(const std::string& text)
{
    std::vector<std::string> out;
    std::string item;
    std::istringstream in(text);
    while (std::getline(in, item, ','))
        out.push_back(item);
    return out;
}

double readNumber(osg::ArgumentParser& args, const std::string& flag, double fallback)
{
    std::string text;
    return readValue(args, flag, text) ? parseNumber(flag, text) : fallback;
}

double readNumber(osg::ArgumentParser& args, const std::string& flag, double fallback, double lo, double hi,
                  const std::string& note)
{
    std::string text;
    if (!readValue(args, flag, text))
        return fallback;
    return rangeChecked(flag, parseNumber(flag, text), lo, hi, note);
}

double rangeChecked(const std::string& flag, double v, double lo, double hi, const std::string& note)
{
    if (v < lo || v > hi)
        throw UsageError(flag + " = " + Json::number(v) + " is outside [" + Json::number(lo) + ", " +
                         Json::number(hi) + "]" + (note.empty() ? "" : " (" + note + ")"));
    return v;
}

long long readInteger(osg::ArgumentParser& args, const std::string& flag, long long fallback, long long lo,
                      long long hi)
{
    std::string text;
    return readValue(args, flag, text) ? parseInteger(flag, text, lo, hi) : fallback;
}

std::vector<int> readIntegerList(osg::ArgumentParser& args, const std::string& flag,
                                 std::vector<int> fallback, int lo, int hi)
{
    std::string text;
    if (!readValue(args, flag, text))
        return fallback;
    std::vector<int> out;
    for (const std::string& item : splitList(text))
        out.push_back(int(parseInteger(flag, item, lo, hi)));
    return out;
}

void rejectLeftovers(osg::ArgumentParser& args)
{
    // What a parser of OSG's (osgViewer::Viewer's) reported first, then anything left over.
    if (args.errors())
    {
        std::ostringstream msg;
        args.writeErrorMessages(msg);
        std::string text = msg.str();
        while (!text.empty() && (text.back() == '\n' || text.back() == ' '))
            text.pop_back();
        throw UsageError(text);
    }
    for (int i = 1; i < args.argc(); ++i)
        throw UsageError(std::string("unknown argument '") + args[i] + "' (see --help)");
}

std::string Json::number(double v)
{
    if (!std::isfinite(v))
        return "null";
    char buf[32];
    std::snprintf(buf, sizeof(buf), "%.10g", v);
    return buf;
}

std::string Json::quote(const std::string& s)
{
    std::string out = "\"";
    for (char c : s)
    {
        if (c == '"' || c == '\\')
            out += '\\', out += c;
        else if (c == '\n')
            out += "\\n";
        else if ((unsigned char)c < 0x20)
        {
            char buf[8];
            std::snprintf(buf, sizeof(buf), "\\u%04x", c);
            out += buf;
        }
        else
            out += c;
    }
    return out + "\"";
}

Json& Json::raw(const std::string& key, const std::string& value)
{
    if (!_body.empty())
        _body += ",";
    _body += quote(key) + ":" + value;
    return *this;
}

Json& Json::field(const std::string& key, double v)
{
    return raw(key, number(v));
}

Json& Json::field(const std::string& key, long long v)
{
    return raw(key, std::to_string(v));
}

Json& Json::field(const std::string& key, bool v)
{
    return raw(key, v ? "true" : "false");
}

Json& Json::field(const std::string& key, const std::string& v)
{
    return raw(key, quote(v));
}

Json& Json::field(const std::string& key, const std::vector<double>& v)
{
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i)
        s += (i ? "," : "") + number(v[i]);
    return raw(key, s + "]");
}

Json& Json::field(const std::string& key, const std::vector<long long>& v)
{
    std::string s = "[";
    for (std::size_t i = 0; i < v.size(); ++i)
        s += (i ? "," : "") + std::to_string(v[i]);
    return raw(key, s + "]");
}

Json& Json::field(const std::string& key, const Json& object)
{
    return raw(key, object.str());
}

Json& Json::field(const std::string& key, const std::vector<Json>& objects)
{
    std::string s = "[";
    for (std::size_t i = 0; i < objects.size(); ++i)
        s += (i ? "," : "") + objects[i].str();
    return raw(key, s + "]");
}

Json& Json::null(const std::string& key)
{
    return raw(key, "null");
}

} // namespace cli
