// The .clouds plugin's option strings: "key=value" tokens for each source, parsed into the
// reader's options. Shared by the plugin and its fuzz target (tests/fuzz).
#ifndef OSGCLOUDS_PLUGIN_OPTIONS_H
#define OSGCLOUDS_PLUGIN_OPTIONS_H

#include <osgClouds/CloudEffects>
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

// What every source takes: the node's mode (a CloudMode preset, "default" unless mode= says),
// and the bare word "volume" (readObject gives the volume rather than a CloudNode).
struct NodeRequest
{
    std::string mode = "default";
    bool volume = false;
};

/** Each applies the "key=value" tokens of its source's keys and of NodeRequest's, and returns
 *  false with error naming the first bad token: a bad value, a key the source does not know (the
 *  error lists the ones it knows) or a key given twice. Bare words other than "volume" are left
 *  to other plugins (OSG's own option flags are words). The values' ranges beyond what a token
 *  can say are the readers' validate() to check. */
bool parseProceduralOptions(const std::string& options, osgClouds::ProceduralCumulusParams& params,
                            NodeRequest& node, std::string& error);
bool parseWrfOptions(const std::string& options, WrfRequest& request, NodeRequest& node, std::string& error);
bool parseVdbOptions(const std::string& options, osgClouds::VdbOptions& vdb, NodeRequest& node,
                     std::string& error);
} // namespace cloudsplugin

#endif
