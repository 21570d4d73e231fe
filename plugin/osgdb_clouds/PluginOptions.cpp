// The .clouds plugin's option strings (see PluginOptions.h).
#include "PluginOptions.h"

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <sstream>
#include <utility>
#include <vector>

namespace cloudsplugin
{
namespace
{
bool parseDouble(const std::string& text, double& value)
{
    if (text.empty())
        return false;
    char* end = nullptr;
    errno = 0;
    double v = std::strtod(text.c_str(), &end);
    if (errno == ERANGE || end != text.c_str() + text.size() || !std::isfinite(v))
        return false;
    value = v;
    return true;
}

bool parseInt(const std::string& text, long long lo, long long hi, long long& value)
{
    if (text.empty())
        return false;
    char* end = nullptr;
    errno = 0;
    long long v = std::strtoll(text.c_str(), &end, 10);
    if (errno == ERANGE || end != text.c_str() + text.size() || v < lo || v > hi)
        return false;
    value = v;
    return true;
}

// Applies the "key=value" tokens the table names; tokens of other keys are left to other readers.
// Each entry parses its value and says what it expects when the value is bad.
struct OptionTable
{
    std::vector<std::pair<std::string, std::function<bool(const std::string&)>>> entries;
    std::vector<std::string> expected;

    void real(const std::string& key, double& value, double lo, double hi)
    {
        entries.emplace_back(key,
                             [&value, lo, hi](const std::string& text)
                             {
                                 double v = 0.0;
                                 if (!parseDouble(text, v) || v < lo || v > hi)
                                     return false;
                                 value = v;
                                 return true;
                             });
        std::ostringstream e;
        e << "a number in [" << lo << ", " << hi << "]";
        expected.push_back(e.str());
    }
    void integer(const std::string& key, int& value, int lo, int hi)
    {
        entries.emplace_back(key,
                             [&value, lo, hi](const std::string& text)
                             {
                                 long long v = 0;
                                 if (!parseInt(text, lo, hi, v))
                                     return false;
                                 value = int(v);
                                 return true;
                             });
        expected.push_back("an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]");
    }
    void finite(const std::string& key, double& value)
    {
        entries.emplace_back(key, [&value](const std::string& text) { return parseDouble(text, value); });
        expected.push_back("a finite number");
    }
    void text(const std::string& key, std::function<bool(const std::string&)> parse, const std::string& what)
    {
        entries.emplace_back(key, std::move(parse));
        expected.push_back(what);
    }

    /** The node's keys, which every source takes. */
    void node(NodeRequest& request)
    {
        text(
            "mode",
            [&request](const std::string& name)
            {
                osgClouds::CloudMode mode;
                if (!osgClouds::CloudMode::preset(name, mode))
                    return false;
                request.mode = name;
                return true;
            },
            "a mode: " + modeNames());
        real("detail", request.detailStrength, 0.0, 1.0);
        real("detailScale", request.detailScale, 1.0, 1e6);
        words.emplace_back("volume", &request.volume);
    }

    static std::string modeNames()
    {
        std::string names;
        for (const std::string& n : osgClouds::CloudMode::presetNames())
            names += (names.empty() ? "" : ", ") + n;
        return names;
    }

    std::string knownKeys() const
    {
        std::string keys;
        for (const auto& e : entries)
            keys += (keys.empty() ? "" : ", ") + e.first;
        return keys;
    }

    bool apply(const std::string& options, const std::string& source, std::string& error,
               NodeRequest& request) const
    {
        std::istringstream in(options);
        std::string token;
        std::vector<std::string> seen;
        while (in >> token)
        {
            const std::size_t eq = token.find('=');
            if (eq == std::string::npos)
            {
                for (const auto& w : words)
                    if (w.first == token)
                        *w.second = true;
                continue;
            }
            const std::string key = token.substr(0, eq), value = token.substr(eq + 1);
            std::size_t e = 0;
            while (e < entries.size() && entries[e].first != key)
                ++e;
            if (e == entries.size() && std::find(request.foreignKeys.begin(), request.foreignKeys.end(),
                                                 key) != request.foreignKeys.end())
            {
                request.ignored.push_back(token);
                continue;
            }
            if (e == entries.size())
            {
                error = "option " + token + ": " + source + " has no option '" + key +
                        "' (its options: " + knownKeys() + ")";
                return false;
            }
            if (std::find(seen.begin(), seen.end(), key) != seen.end())
            {
                error = "option " + token + ": '" + key + "' is given more than once";
                return false;
            }
            seen.push_back(key);
            if (!entries[e].second(value))
            {
                error = "option " + token + " is not " + expected[e];
                return false;
            }
        }
        return true;
    }

    std::vector<std::pair<std::string, bool*>> words;
};

// The procedural field's parameters; their ranges are makeProceduralCumulus()'s to check.
OptionTable proceduralTable(osgClouds::ProceduralCumulusParams& p)
{
    OptionTable t;
    t.integer("nx", p.nx, 0, 1 << 30);
    t.integer("ny", p.ny, 0, 1 << 30);
    t.integer("nz", p.nz, 0, 1 << 30);
    t.finite("sizeX", p.sizeX);
    t.finite("sizeY", p.sizeY);
    t.finite("height", p.height);
    t.finite("cloudBase", p.cloudBase);
    t.finite("cloudTop", p.cloudTop);
    t.finite("coverage", p.coverage);
    t.finite("peakExtinction", p.peakExtinction);
    t.finite("albedo", p.albedo);
    t.finite("g", p.g);
    t.finite("smallParticleShare", p.smallParticleShare);
    t.text(
        "seed",
        [&p](const std::string& text)
        {
            long long v = 0;
            if (!parseInt(text, 0, 0xffffffffll, v))
                return false;
            p.seed = std::uint32_t(v);
            return true;
        },
        "an integer in [0, 4294967295]");
    return t;
}

OptionTable wrfTable(WrfRequest& r)
{
    OptionTable t;
    t.text(
        "time",
        [&r](const std::string& text)
        {
            if (text == "all")
            {
                r.all = true;
                return true;
            }
            double v = 0.0;
            if (!parseDouble(text, v) || v < 0.0 || v > double(1 << 20))
                return false;
            r.time = v;
            return true;
        },
        "a time step index >= 0 (fractional between two steps) or all");
    t.integer("levels", r.options.levels, 0, 2048);
    t.real("weatherSpeed", r.speed, 0.0, 1e6);
    t.text(
        "species",
        [&r](const std::string& text)
        {
            // A comma-separated subset of the default species, e.g. QCLOUD,QICE.
            std::vector<osgClouds::WrfSpecies> chosen;
            std::istringstream in(text);
            std::string name;
            while (std::getline(in, name, ','))
            {
                bool found = false;
                for (const osgClouds::WrfSpecies& s : osgClouds::WrfSpecies::defaults())
                    if (s.variable == name)
                    {
                        chosen.push_back(s);
                        found = true;
                    }
                if (!found)
                    return false;
            }
            if (chosen.empty())
                return false;
            r.options.species = chosen;
            return true;
        },
        "a comma-separated list of QCLOUD, QICE, QSNOW, QRAIN, QGRAUP");
    return t;
}

OptionTable vdbTable(osgClouds::VdbOptions& o)
{
    OptionTable t;
    t.text(
        "grid",
        [&o](const std::string& text)
        {
            o.grid = text;
            return !text.empty();
        },
        "a grid name");
    t.real("extinctionScale", o.extinctionScale, 0.0, 1e3);
    t.real("metresPerUnit", o.metresPerUnit, 1e-6, 1e6);
    t.real("baseAltitude", o.baseAltitude, -1e6, 1e6);
    t.text(
        "up",
        [&o](const std::string& text)
        {
            if (text != "y" && text != "z")
                return false;
            o.up = text[0];
            return true;
        },
        "y or z");
    t.integer("downsample", o.downsample, 1, 64);
    t.real("albedo", o.albedo, 0.0, 1.0);
    t.real("g", o.g, -0.999, 0.999);
    t.real("rayleighShare", o.rayleighShare, 0.0, 1.0);
    return t;
}

} // namespace

std::vector<std::string> pluginKeys()
{
    osgClouds::ProceduralCumulusParams p;
    WrfRequest w;
    osgClouds::VdbOptions v;
    NodeRequest n;
    std::vector<std::string> keys;
    for (OptionTable t : {proceduralTable(p), wrfTable(w), vdbTable(v)})
    {
        t.node(n);
        for (const auto& e : t.entries)
            if (std::find(keys.begin(), keys.end(), e.first) == keys.end())
                keys.push_back(e.first);
    }
    return keys;
}

bool parseProceduralOptions(const std::string& options, osgClouds::ProceduralCumulusParams& params,
                            NodeRequest& node, std::string& error)
{
    OptionTable t = proceduralTable(params);
    t.node(node);
    return t.apply(options, "procedural.clouds", error, node);
}

bool parseWrfOptions(const std::string& options, WrfRequest& request, NodeRequest& node, std::string& error)
{
    OptionTable t = wrfTable(request);
    t.node(node);
    return t.apply(options, "a WRF file (.nc.clouds)", error, node);
}

bool parseVdbOptions(const std::string& options, osgClouds::VdbOptions& vdb, NodeRequest& node,
                     std::string& error)
{
    OptionTable t = vdbTable(vdb);
    t.node(node);
    return t.apply(options, "an OpenVDB file (.vdb.clouds)", error, node);
}
} // namespace cloudsplugin
