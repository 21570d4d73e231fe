/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// Shader sources: the embedded copies, the OSG_FILE_PATH override and the run-time flattener of
// `#pragma include` lines. The flattening rules are those of cmake/EmbedShaders.cmake, which
// writes the embedded copies; any change here must be made there too (test_shaders compares).
#include <osgClouds/Shaders>

#include "render/EmbeddedShaders.h"

#include <osg/Notify>
#include <osgDB/FileUtils>

#include <algorithm>
#include <fstream>
#include <regex>
#include <set>
#include <sstream>

#define LC "[osgClouds::Shaders] "

namespace osgClouds
{

namespace
{
using detail::EmbeddedShader;

const EmbeddedShader* findEmbedded(const std::string& name)
{
    for (std::size_t i = 0; i < detail::kEmbeddedShaderCount; ++i)
        if (name == detail::kEmbeddedShaders[i].name)
            return &detail::kEmbeddedShaders[i];
    return nullptr;
}

std::string join(const char* const* chunks, std::size_t count)
{
    std::string text;
    for (std::size_t i = 0; i < count; ++i)
        text += chunks[i];
    return text;
}

// Line endings become "\n", as the build step makes them (a raw literal cannot hold a "\r" that
// survives every compiler's reading of the source anyway).
std::string withoutCarriageReturns(std::string text)
{
    text.erase(std::remove(text.begin(), text.end(), '\r'), text.end());
    return text;
}

// The text of one file: from the path when osgDB finds it there, else the embedded copy of the
// file itself (not flattened; the flattener resolves its includes the same way).
bool resolve(const std::string& name, std::string& text)
{
    const std::string path = osgDB::findDataFile(name);
    if (!path.empty())
    {
        std::ifstream in(path.c_str(), std::ios::in | std::ios::binary);
        if (in.is_open())
        {
            std::ostringstream s;
            s << in.rdbuf();
            OSG_NOTICE << LC << "using " << path << std::endl;
            text = withoutCarriageReturns(s.str());
            return true;
        }
        OSG_WARN << LC << "cannot read " << path << ", falling back to the embedded " << name << std::endl;
    }
    if (const EmbeddedShader* e = findEmbedded(name))
    {
        text = join(e->raw, e->rawChunks);
        return true;
    }
    return false;
}

// The state of one shader's flattening: files included so far (each once) and the next
// source-string number.
struct Flattener
{
    std::set<std::string> seen;
    int nextString = 1;

    std::string flatten(const std::string& name, const std::string& text, int sourceNumber)
    {
        static const std::regex directive("[ \t]*#[ \t]*pragma[ \t]+include[ \t]+([A-Za-z0-9_.-]+)[ \t]*");
        std::string result;
        std::size_t pos = 0;
        int line = 1;
        while (pos < text.size())
        {
            const std::size_t nl = text.find('\n', pos);
            const std::string current =
                text.substr(pos, nl == std::string::npos ? std::string::npos : nl - pos);
            pos = nl == std::string::npos ? text.size() : nl + 1;
            std::smatch m;
            if (!std::regex_match(current, m, directive))
            {
                result += current + "\n";
                ++line;
                continue;
            }
            const std::string included = m[1].str();
            std::string body;
            if (seen.count(included))
                result += "// osgClouds: " + included + " is already included above\n";
            else if (!resolve(included, body))
            {
                const std::string error = "cannot find the include '" + included + "' (from " + name +
                                          " line " + std::to_string(line) + ")";
                OSG_WARN << LC << error << std::endl;
                result += "#error osgClouds: " + error + "\n";
            }
            else
            {
                const int k = nextString++;
                seen.insert(included);
                const std::string flat = flatten(included, body, k);
                result += "// osgClouds: begin " + included + " (source string " + std::to_string(k) +
                          ")\n#line 1 " + std::to_string(k) + "\n" + flat + "#line " +
                          std::to_string(line + 1) + " " + std::to_string(sourceNumber) + "\n";
            }
            ++line;
        }
        return result;
    }
};
} // namespace

std::string shaderSource(const std::string& name)
{
    std::string text;
    if (!resolve(name, text))
    {
        OSG_WARN << LC << "no shader '" << name
                 << "': not on the data file path (OSG_FILE_PATH) and not embedded" << std::endl;
        return std::string();
    }
    Flattener f;
    f.seen.insert(name);
    return f.flatten(name, text, 0);
}

std::string embeddedShaderSource(const std::string& name)
{
    const EmbeddedShader* e = findEmbedded(name);
    return e ? join(e->flat, e->flatChunks) : std::string();
}

std::vector<std::string> shaderNames()
{
    std::vector<std::string> names;
    for (std::size_t i = 0; i < detail::kEmbeddedShaderCount; ++i)
        names.push_back(detail::kEmbeddedShaders[i].name);
    return names;
}

} // namespace osgClouds
