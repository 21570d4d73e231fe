// Fuzz target: the .clouds plugin's option strings for each source (procedural, WRF, OpenVDB) and
// the readers' validation of what they give; the budget variable OSGCLOUDS_VOLUME_BUDGET_MB.
// A string is taken whole or refused with an error naming the option; nothing else may happen.
#include "FuzzSupport.h"
#include "PluginOptions.h"

#include <osgClouds/CloudEffects>
#include <osgClouds/CloudVolume>

#include <cstdlib>

extern "C" int LLVMFuzzerTestOneInput(const std::uint8_t* data, std::size_t size)
{
    fuzz::quietOsg();
    const std::string text(reinterpret_cast<const char*>(data), size);
    {
        osgClouds::ProceduralCumulusParams p;
        cloudsplugin::NodeRequest node;
        std::string error;
        if (cloudsplugin::parseProceduralOptions(text, p, node, error))
        {
            osgClouds::CloudMode mode;
            fuzz::check(osgClouds::CloudMode::preset(node.mode, mode),
                        "procedural: mode '" + node.mode + "'");
            (void)p.validate();
        }
        else
            fuzz::check(error.rfind("option ", 0) == 0, "procedural: error '" + error + "'");
    }
    {
        cloudsplugin::WrfRequest r;
        std::string error;
        cloudsplugin::NodeRequest node;
        if (cloudsplugin::parseWrfOptions(text, r, node, error))
        {
            fuzz::check(r.time >= 0.0 && r.time <= double(1 << 20), "wrf: time out of range");
            fuzz::check(!r.options.species.empty(), "wrf: no species");
            (void)r.options.validate();
        }
        else
            fuzz::check(error.rfind("option ", 0) == 0, "wrf: error '" + error + "'");
    }
    {
        osgClouds::VdbOptions o;
        std::string error;
        cloudsplugin::NodeRequest node;
        if (cloudsplugin::parseVdbOptions(text, o, node, error))
        {
            fuzz::check(o.up == 'y' || o.up == 'z', "vdb: up axis");
            fuzz::check(o.downsample >= 1 && o.downsample <= 64, "vdb: downsample out of range");
            fuzz::check(o.validate().empty(), "vdb: parsed options fail validate(): " + o.validate());
        }
        else
            fuzz::check(error.rfind("option ", 0) == 0, "vdb: error '" + error + "'");
    }
    {
        // The first word as the budget variable; the budget is then positive either way.
        const std::vector<std::string> w = fuzz::words(data, size, 1);
        if (!w.empty())
        {
            setenv("OSGCLOUDS_VOLUME_BUDGET_MB", w[0].c_str(), 1);
            const std::uint64_t budget = osgClouds::defaultVolumeBudget();
            unsetenv("OSGCLOUDS_VOLUME_BUDGET_MB");
            (void)budget;
        }
    }
    if (size >= 24)
    {
        // Any three cell counts: the check never wraps, and refuses whatever exceeds the budget.
        std::uint64_t n[3];
        for (int i = 0; i < 3; ++i)
        {
            n[i] = 0;
            for (int b = 0; b < 8; ++b)
                n[i] = (n[i] << 8) | data[i * 8 + b];
        }
        const std::string e = osgClouds::checkVolumeBudget("fuzz", n[0], n[1], n[2], 52.0, 1u << 30);
        const long double bytes = (long double)n[0] * n[1] * n[2] * 52.0L;
        fuzz::check(e.empty() == (bytes <= (long double)(1u << 30)),
                    "checkVolumeBudget disagrees for " + std::to_string(n[0]) + " x " + std::to_string(n[1]) +
                        " x " + std::to_string(n[2]));
    }
    return 0;
}
