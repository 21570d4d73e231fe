// The .clouds pseudo-loader: "<source>.clouds" reads a cloud volume from <source>.
//   procedural.clouds    the built-in procedural cumulus field, shaped by the options string
//                        (e.g. "seed=7 coverage=0.5 nx=200 ny=200 nz=40").
//   <file>.nc.clouds     a WRF output file (osgClouds::readWrf), options "time=<step>|all
//                        levels=<n> weatherSpeed=<x>", found on the osgDB data path.
//   <file>.vdb.clouds    an OpenVDB float grid (osgClouds::readVdb), options "grid=<name>
//                        extinctionScale=<1/m> metresPerUnit=<m> up=y|z downsample=<n> ...".
// readNode (and readObject, unless the option "volume" is given) returns a CloudNode in the mode
// the option mode= names ("default": the kit's own lighting, as CloudMode::preset gives it).

#include <osgClouds/CloudNode>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/VdbReader>
#include <osgClouds/VolumeFile>
#include <osgClouds/WrfReader>

#include "PluginOptions.h"

#include <osg/Notify>
#include <osgDB/FileNameUtils>
#include <osgDB/FileUtils>
#include <osgDB/Registry>

#include <cerrno>
#include <errno.h>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <utility>
#include <vector>
#include <sstream>

#define LC "[osgdb_clouds] "

namespace
{
/** The running program is OSG's osgconv (its debug build is osgconvd). */
bool runningInOsgconv()
{
    const std::string name = program_invocation_short_name ? program_invocation_short_name : "";
    return name == "osgconv" || name == "osgconvd";
}

/** The "key=" options of OSG's own formats (the osg/osgt/osgb and ive plugins): osgconv passes its
 *  -O string to the writer as well as to the reader. A fixed list: the Registry's list of loaded
 *  reader-writers is not safe to walk while another thread (the database pager) loads one. */
const char* const kOsgFormatKeys[] = {
    "Compressor", "WriteImageHint", "SchemaFile", "TargetFileVersion", "TerrainMaximumErrorToSizeRatio",
    "precision"};

/** The keys an option string may hold for others than this source: the plugin's other sources'
 *  and OSG's formats'. */
std::vector<std::string> foreignKeys()
{
    std::vector<std::string> keys = cloudsplugin::pluginKeys();
    keys.insert(keys.end(), std::begin(kOsgFormatKeys), std::end(kOsgFormatKeys));
    return keys;
}
} // namespace

class ReaderWriterClouds : public osgDB::ReaderWriter
{
public:
    ReaderWriterClouds()
    {
        supportsExtension("clouds",
                          "osgClouds pseudo-loader: <source>.clouds (procedural, .nc WRF, .vdb OpenVDB)");
        supportsOption("mode=<name>", "the CloudNode's mode, a CloudMode preset: naive, default, octaves, "
                                      "rtrc, cvvr, paper (default: default)");
        supportsOption("detail=<0..1> detailScale=<m>",
                       "the CloudNode's sub-grid detail: its strength (default 0: none) and its noise's tile "
                       "(default 2000 m)");
        supportsOption("volume", "readObject gives the bare CloudVolume instead of a CloudNode holding it");
        supportsOption("seed=<n>", "procedural: seed of the field (default 1)");
        supportsOption("nx=<n> ny=<n> nz=<n>", "procedural: grid cells (default 400 400 50)");
        supportsOption("sizeX=<m> sizeY=<m> height=<m>", "procedural: extent in metres");
        supportsOption("cloudBase=<m> cloudTop=<m>", "procedural: cloud base and highest top, metres");
        supportsOption("coverage=<0..1>", "procedural: fraction of the sky covered");
        supportsOption("peakExtinction=<1/m>", "procedural: extinction inside the clouds");
        supportsOption("albedo=<0..1> g=<-1..1> smallParticleShare=<0..1>", "procedural: optics");
        supportsOption("time=<step>|all",
                       "WRF (.nc.clouds): time step index, fractional to interpolate between two "
                       "steps, or all (the node animates through them; default 0)");
        supportsOption("levels=<n>",
                       "WRF (.nc.clouds): uniform levels of the volume (default twice the model's)");
        supportsOption("species=<Q,...>",
                       "WRF: the hydrometeors read (default QCLOUD,QICE,QSNOW,QRAIN,QGRAUP)");
        supportsOption("weatherSpeed=<x>",
                       "WRF with time=all: weather seconds per simulation second (default 1)");
        supportsOption("grid=<name>", "OpenVDB (.vdb.clouds): the float grid (default density)");
        supportsOption("extinctionScale=<1/m>", "OpenVDB: extinction at density 1 (default 0.05)");
        supportsOption("metresPerUnit=<m>", "OpenVDB: metres per world unit (default 10)");
        supportsOption("baseAltitude=<m>", "OpenVDB: altitude of the volume's base (default 1000)");
        supportsOption("up=y|z", "OpenVDB: the file's up axis (default y)");
        supportsOption("downsample=<n>", "OpenVDB: average n^3 voxel blocks (default 1)");
        supportsOption("albedo=<0..1> g=<-1..1> rayleighShare=<0..1>", "OpenVDB: optics");
    }

    const char* className() const override { return "osgClouds volume pseudo-loader"; }

    /** A CloudNode holding the volume, as osgconv and osgviewer expect of a scene file (osgconv
     *  3.6.5 reads with readObject); with the option "volume", the bare CloudVolume. */
    ReadResult readObject(const std::string& fileName, const Options* options) const override
    {
        return read(fileName, options, false);
    }

    ReadResult readNode(const std::string& fileName, const Options* options) const override
    {
        return read(fileName, options, true);
    }

private:
    /** The source as a CloudNode lit and drawn in its mode (the "default" preset unless mode=
     *  says), or, for readObject with "volume", the bare volume (or the CloudVolumeSequence of
     *  time=all). */
    ReadResult read(const std::string& fileName, const Options* options, bool asNode) const
    {
        cloudsplugin::NodeRequest request;
        request.foreignKeys = foreignKeys();
        ReadResult r = readVolume(fileName, options, asNode, request);
        if (!r.getObject())
            return r;
        for (const std::string& token : request.ignored)
            OSG_NOTICE << LC << fileName << ": option " << token << " is not this source's; left to others"
                       << std::endl;
        if (!asNode && request.volume)
        {
            // osgconv 3.6 writes only nodes and images: given any other object it dereferences its
            // empty list of nodes and crashes. Refused here, with the way to get the volume.
            if (runningInOsgconv())
                return failed(fileName + ": the option volume gives a bare CloudVolume, which osgconv cannot "
                                         "write (it writes nodes); convert without it: the file then holds a "
                                         "CloudNode with the volume, which readVolumeFile() and "
                                         "osgclouds_bench info read");
            return r;
        }
        osg::ref_ptr<osgClouds::CloudNode> node = dynamic_cast<osgClouds::CloudNode*>(r.getObject());
        if (!node)
        {
            node = new osgClouds::CloudNode;
            node->setVolume(dynamic_cast<osgClouds::CloudVolume*>(r.getObject()));
        }
        osgClouds::CloudMode mode;
        osgClouds::CloudMode::preset(request.mode, mode); // parsed: a known name
        mode.renderSettings.detailStrength = request.detailStrength;
        mode.renderSettings.detailScale = request.detailScale;
        node->setMode(mode);
        node->setName(osgDB::getSimpleFileName(osgDB::getNameLessExtension(fileName)));
        OSG_INFO << LC << fileName << ": a CloudNode in mode " << request.mode << std::endl;
        return node.get();
    }

    /** The volume (or, for time=all, the CloudVolumeSequence; with asNode the CloudNode playing it). */
    ReadResult readVolume(const std::string& fileName, const Options* options, bool asNode,
                          cloudsplugin::NodeRequest& request) const
    {
        std::string ext = osgDB::getLowerCaseFileExtension(fileName);
        if (!acceptsExtension(ext))
            return ReadResult::FILE_NOT_HANDLED;

        std::string source = osgDB::getNameLessExtension(fileName);
        std::string sourceName = osgDB::getSimpleFileName(source);
        if (sourceName == "procedural" || sourceName.rfind("procedural.", 0) == 0)
            return readProcedural(fileName, options, request);

        std::string sourceExt = osgDB::getLowerCaseFileExtension(source);
        if (sourceExt != "nc" && sourceExt != "vdb")
            return ReadResult::FILE_NOT_HANDLED;
        const std::string path = osgDB::findDataFile(source, options);
        if (path.empty())
        {
            OSG_WARN << LC << fileName << ": " << source << " not found" << std::endl;
            return ReadResult::FILE_NOT_FOUND;
        }
        return sourceExt == "nc" ? readWrf(fileName, path, options, asNode, request)
                                 : readVdb(fileName, path, options, request);
    }

    static ReadResult failed(const std::string& error)
    {
        OSG_WARN << LC << error << std::endl;
        return ReadResult(error);
    }

    static std::string optionString(const Options* options)
    {
        return options ? options->getOptionString() : std::string();
    }

    ReadResult readWrf(const std::string& fileName, const std::string& path, const Options* options,
                       bool asNode, cloudsplugin::NodeRequest& node) const
    {
        cloudsplugin::WrfRequest request;
        std::string error;
        if (!cloudsplugin::parseWrfOptions(optionString(options), request, node, error))
            return failed(fileName + ": " + error);
        osgClouds::WrfReport report;
        if (request.all)
        {
            osg::ref_ptr<osgClouds::CloudVolumeSequence> sequence =
                osgClouds::readWrfSequence(path, request.options, report, error);
            if (!sequence)
                return failed(error);
            // As an object with "volume", time=all is the sequence itself.
            if (!asNode && node.volume)
                return sequence.get();
            osg::ref_ptr<osgClouds::CloudNode> cloudNode = new osgClouds::CloudNode;
            cloudNode->setVolume(sequence->getStep(0));
            osg::ref_ptr<osgClouds::CloudWeatherCallback> weather =
                new osgClouds::CloudWeatherCallback(sequence.get());
            weather->setSpeed(request.speed);
            cloudNode->addUpdateCallback(weather.get());
            return cloudNode.get();
        }
        osg::ref_ptr<osgClouds::CloudVolume> volume =
            osgClouds::readWrfAtTime(path, request.options, request.time, report, error);
        if (!volume)
            return failed(error);
        return volume.get();
    }

    ReadResult readVdb(const std::string& fileName, const std::string& path, const Options* options,
                       cloudsplugin::NodeRequest& node) const
    {
        osgClouds::VdbOptions o;
        std::string error;
        if (!cloudsplugin::parseVdbOptions(optionString(options), o, node, error))
            return failed(fileName + ": " + error);
        osgClouds::VdbReport report;
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::readVdb(path, o, report, error);
        if (!volume)
            return failed(error);
        return volume.get();
    }

    ReadResult readProcedural(const std::string& fileName, const Options* options,
                              cloudsplugin::NodeRequest& node) const
    {
        osgClouds::ProceduralCumulusParams params;
        std::string error;
        if (!cloudsplugin::parseProceduralOptions(optionString(options), params, node, error))
            return failed(fileName + ": " + error);
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::makeProceduralCumulus(params, &error);
        if (!volume)
            return failed(fileName + ": " + error);
        OSG_INFO << LC << fileName << ": procedural field " << params.nx << "x" << params.ny << "x"
                 << params.nz << ", seed " << params.seed << std::endl;
        return volume.get();
    }
};

REGISTER_OSGPLUGIN(clouds, ReaderWriterClouds)
