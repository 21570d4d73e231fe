// The .clouds plugin's option strings: "key=value" tokens for each source, parsed into the
// reader's options. Shared by the plugin and its fuzz target (tests/fuzz).
#ifndef OSGCLOUDS_PLUGIN_OPTIONS_H
#define OSGCLOUDS_PLUGIN_OPTIONS_H

#include <osgClouds/CloudEffects>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <string>
#include <vector>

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
    /** The sub-grid detail (RenderSettings::detailStrength, detailScale): detail=, detailScale=. */
    double detailStrength = 0.0, detailScale = 2000.0;
    bool volume = false;
    /** Keys that are not this source's but another's: the plugin's other sources (one option
     *  string serves every file osgviewer or osgconv reads) and OSG's own readers and writers
     *  (osgconv hands its -O string to the writer too: Compressor=, WriteImageHint=). Such a
     *  token is left alone and named in ignored. */
    std::vector<std::string> foreignKeys;
    std::vector<std::string> ignored;
};

/** Every key the plugin's sources take (for NodeRequest::foreignKeys). */
std::vector<std::string> pluginKeys();

/** Each applies the "key=value" tokens of its source's keys and of NodeRequest's, and returns
 *  false with error naming the first bad token: a bad value, a key nobody knows (neither the
 *  source nor NodeRequest::foreignKeys; the error lists the source's keys) or a key given twice. Bare words
 * other than "volume" are left to other plugins (OSG's own option flags are words). The values' ranges beyond
 * what a token can say are the readers' validate() to check. */
bool parseProceduralOptions(const std::string& options, osgClouds::ProceduralCumulusParams& params,
                            NodeRequest& node, std::string& error);
bool parseWrfOptions(const std::string& options, WrfRequest& request, NodeRequest& node, std::string& error);
bool parseVdbOptions(const std::string& options, osgClouds::VdbOptions& vdb, NodeRequest& node,
                     std::string& error);
} // namespace cloudsplugin

#endif
