// The .clouds pseudo-loader: "<source>.clouds" reads a cloud volume from <source>.
//   procedural.clouds    the built-in procedural cumulus field, shaped by the options string
//                        (e.g. "seed=7 coverage=0.5 nx=200 ny=200 nz=40").
//   <file>.nc.clouds     a WRF output file (osgClouds::readWrf), options "time=<step>|all
//                        levels=<n> weatherSpeed=<x>", found on the osgDB data path.
//   <file>.vdb.clouds    an OpenVDB float grid (osgClouds::readVdb), options "grid=<name>
//                        extinctionScale=<1/m> metresPerUnit=<m> up=y|z downsample=<n> ...".
// readNode (and readObject, unless the option "volume" is given) returns a CloudNode.

#include <osgClouds/CloudNode>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/VdbReader>
#include <osgClouds/WrfReader>

#include <osg/Notify>
#include <osgDB/FileNameUtils>
#include <osgDB/FileUtils>
#include <osgDB/Registry>

#include <cerrno>
#include <cmath>
#include <cstdlib>
#include <functional>
#include <utility>
#include <vector>
#include <sstream>

#define LC "[osgdb_clouds] "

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
        entries.emplace_back(key, [&value, lo, hi](const std::string& text) {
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
        entries.emplace_back(key, [&value, lo, hi](const std::string& text) {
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

    bool apply(const std::string& options, std::string& error) const
    {
        std::istringstream in(options);
        std::string token;
        while (in >> token)
        {
            const std::size_t eq = token.find('=');
            if (eq == std::string::npos)
                continue;
            const std::string key = token.substr(0, eq), value = token.substr(eq + 1);
            for (std::size_t e = 0; e < entries.size(); ++e)
                if (entries[e].first == key && !entries[e].second(value))
                {
                    error = "option " + token + " is not " + expected[e];
                    return false;
                }
        }
        return true;
    }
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
    t.text("seed",
           [&p](const std::string& text) {
               long long v = 0;
               if (!parseInt(text, 0, 0xffffffffll, v))
                   return false;
               p.seed = std::uint32_t(v);
               return true;
           },
           "an integer in [0, 4294967295]");
    return t;
}

// WRF: "time=<step>" (an index, a fractional index between two steps, or "all").
struct WrfRequest
{
    osgClouds::WrfOptions options;
    double time = 0.0;
    bool all = false;
    double speed = 1.0;
};

OptionTable wrfTable(WrfRequest& r)
{
    OptionTable t;
    t.text("time",
           [&r](const std::string& text) {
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
    t.text("species",
           [&r](const std::string& text) {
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
    t.text("grid",
           [&o](const std::string& text) {
               o.grid = text;
               return !text.empty();
           },
           "a grid name");
    t.real("extinctionScale", o.extinctionScale, 0.0, 1e3);
    t.real("metresPerUnit", o.metresPerUnit, 1e-6, 1e6);
    t.real("baseAltitude", o.baseAltitude, -1e6, 1e6);
    t.text("up",
           [&o](const std::string& text) {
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

bool hasToken(const osgDB::Options* options, const std::string& word)
{
    if (!options)
        return false;
    std::istringstream in(options->getOptionString());
    std::string token;
    while (in >> token)
        if (token == word)
            return true;
    return false;
}
} // namespace

class ReaderWriterClouds : public osgDB::ReaderWriter
{
public:
    ReaderWriterClouds()
    {
        supportsExtension("clouds", "osgClouds pseudo-loader: <source>.clouds (procedural, .nc WRF, .vdb OpenVDB)");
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
        supportsOption("levels=<n>", "WRF (.nc.clouds): uniform levels of the volume (default twice the model's)");
        supportsOption("species=<Q,...>", "WRF: the hydrometeors read (default QCLOUD,QICE,QSNOW,QRAIN,QGRAUP)");
        supportsOption("weatherSpeed=<x>", "WRF with time=all: weather seconds per simulation second (default 1)");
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
     *  3.6.5 reads with readObject and cannot write an object that is not a node); with the option
     *  "volume", the bare CloudVolume. */
    ReadResult readObject(const std::string& fileName, const Options* options) const override
    {
        if (hasToken(options, "volume"))
            return readVolume(fileName, options);
        return readNode(fileName, options);
    }

    ReadResult readNode(const std::string& fileName, const Options* options) const override
    {
        ReadResult r = readVolume(fileName, options, true);
        if (!r.getObject())
            return r;
        osg::ref_ptr<osgClouds::CloudNode> node = dynamic_cast<osgClouds::CloudNode*>(r.getObject());
        if (!node)
        {
            node = new osgClouds::CloudNode;
            node->setVolume(dynamic_cast<osgClouds::CloudVolume*>(r.getObject()));
        }
        node->setName(osgDB::getSimpleFileName(osgDB::getNameLessExtension(fileName)));
        return node.get();
    }

private:
    /** The volume (or, for time=all, the CloudVolumeSequence; with asNode the CloudNode playing it). */
    ReadResult readVolume(const std::string& fileName, const Options* options, bool asNode = false) const
    {
        std::string ext = osgDB::getLowerCaseFileExtension(fileName);
        if (!acceptsExtension(ext))
            return ReadResult::FILE_NOT_HANDLED;

        std::string source = osgDB::getNameLessExtension(fileName);
        std::string sourceName = osgDB::getSimpleFileName(source);
        if (sourceName == "procedural" || sourceName.rfind("procedural.", 0) == 0)
            return readProcedural(fileName, options);

        std::string sourceExt = osgDB::getLowerCaseFileExtension(source);
        if (sourceExt != "nc" && sourceExt != "vdb")
            return ReadResult::FILE_NOT_HANDLED;
        const std::string path = osgDB::findDataFile(source, options);
        if (path.empty())
        {
            OSG_WARN << LC << fileName << ": " << source << " not found" << std::endl;
            return ReadResult::FILE_NOT_FOUND;
        }
        return sourceExt == "nc" ? readWrf(fileName, path, options, asNode) : readVdb(fileName, path, options);
    }

    static ReadResult failed(const std::string& error)
    {
        OSG_WARN << LC << error << std::endl;
        return ReadResult(error);
    }

    ReadResult readWrf(const std::string& fileName, const std::string& path, const Options* options,
                       bool asNode) const
    {
        WrfRequest request;
        std::string error;
        if (options && !wrfTable(request).apply(options->getOptionString(), error))
            return failed(fileName + ": " + error);
        osgClouds::WrfReport report;
        if (request.all || request.time != std::floor(request.time))
        {
            osg::ref_ptr<osgClouds::CloudVolumeSequence> sequence =
                osgClouds::readWrfSequence(path, request.options, report, error);
            if (!sequence)
                return failed(error);
            if (!request.all)
            {
                if (request.time > double(sequence->getNumSteps() - 1))
                    return failed("WRF file " + path + ": time step " + std::to_string(request.time) +
                                  " asked for, the file has " + std::to_string(sequence->getNumSteps()));
                const unsigned a = unsigned(std::floor(request.time));
                osg::ref_ptr<osgClouds::CloudVolume> between = osgClouds::interpolateVolumes(
                    *sequence->getStep(a), *sequence->getStep(a + 1), request.time - double(a), error);
                if (!between)
                    return failed("WRF file " + path + ": " + error);
                return between.get();
            }
            // As an object, time=all is the sequence itself.
            if (!asNode)
                return sequence.get();
            osg::ref_ptr<osgClouds::CloudNode> node = new osgClouds::CloudNode;
            node->setVolume(sequence->getStep(0));
            osg::ref_ptr<osgClouds::CloudWeatherCallback> weather =
                new osgClouds::CloudWeatherCallback(sequence.get());
            weather->setSpeed(request.speed);
            node->addUpdateCallback(weather.get());
            return node.get();
        }
        request.options.timeStep = int(request.time);
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::readWrf(path, request.options, report, error);
        if (!volume)
            return failed(error);
        return volume.get();
    }

    ReadResult readVdb(const std::string& fileName, const std::string& path, const Options* options) const
    {
        osgClouds::VdbOptions o;
        std::string error;
        if (options && !vdbTable(o).apply(options->getOptionString(), error))
            return failed(fileName + ": " + error);
        osgClouds::VdbReport report;
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::readVdb(path, o, report, error);
        if (!volume)
            return failed(error);
        return volume.get();
    }

    ReadResult readProcedural(const std::string& fileName, const Options* options) const
    {
        osgClouds::ProceduralCumulusParams params;
        std::string error;
        if (options && !proceduralTable(params).apply(options->getOptionString(), error))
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
