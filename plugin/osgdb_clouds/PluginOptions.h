// The .clouds plugin's option strings: "key=value" tokens for each source, parsed into the
// reader's options. Shared by the plugin and its fuzz target (tests/fuzz).
#ifndef OSGCLOUDS_PLUGIN_OPTIONS_H
#define OSGCLOUDS_PLUGIN_OPTIONS_H

#include <osgClouds/ProceduralCumulus>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <string>

namespace cloudsplugin
{
// WRF: "time=<step>" (an index, a fractional index between two steps, or "all").
struct WrfRequest
{
    osgClouds::WrfOptions options;
    double time = 0.0;
    bool all = false;
    double speed = 1.0;
};

/** Each applies the tokens of its source's keys (others are left alone) and returns false with
 *  error naming the first bad token. The values' ranges beyond what a token can say are the
 *  readers' validate() to check. */
bool parseProceduralOptions(const std::string& options, osgClouds::ProceduralCumulusParams& params,
                            std::string& error);
bool parseWrfOptions(const std::string& options, WrfRequest& request, std::string& error);
bool parseVdbOptions(const std::string& options, osgClouds::VdbOptions& vdb, std::string& error);
} // namespace cloudsplugin

#endif
