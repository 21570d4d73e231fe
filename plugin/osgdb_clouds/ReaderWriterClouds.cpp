// The .clouds pseudo-loader: "<source>.clouds" reads a cloud volume from <source>.
//   procedural.clouds    the built-in procedural cumulus field, shaped by the options string
//                        (e.g. "seed=7 coverage=0.5 nx=200 ny=200 nz=40").
//   <file>.nc.clouds     a WRF output file (osgClouds::readWrf), options "time=<step>
//                        levels=<n>", found on the osgDB data path.
// OpenVDB sources are recognised and refused plainly until their reader lands.

#include <osgClouds/CloudNode>
#include <osgClouds/ProceduralCumulus>
#include <osgClouds/WrfReader>

#include <osg/Notify>
#include <osgDB/FileNameUtils>
#include <osgDB/FileUtils>
#include <osgDB/Registry>

#include <cerrno>
#include <cmath>
#include <cstdlib>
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

// Applies "key=value" tokens to the procedural parameters; unknown keys are left for other
// readers (osgDB passes one options string to every plugin) and only logged at INFO level.
bool applyProceduralOptions(const std::string& options, osgClouds::ProceduralCumulusParams& p,
                            std::string& error)
{
    std::istringstream in(options);
    std::string token;
    while (in >> token)
    {
        std::size_t eq = token.find('=');
        if (eq == std::string::npos)
            continue;
        std::string key = token.substr(0, eq), text = token.substr(eq + 1);
        double* real = nullptr;
        int* integer = nullptr;
        if (key == "nx")
            integer = &p.nx;
        else if (key == "ny")
            integer = &p.ny;
        else if (key == "nz")
            integer = &p.nz;
        else if (key == "sizeX")
            real = &p.sizeX;
        else if (key == "sizeY")
            real = &p.sizeY;
        else if (key == "height")
            real = &p.height;
        else if (key == "cloudBase")
            real = &p.cloudBase;
        else if (key == "cloudTop")
            real = &p.cloudTop;
        else if (key == "coverage")
            real = &p.coverage;
        else if (key == "peakExtinction")
            real = &p.peakExtinction;
        else if (key == "albedo")
            real = &p.albedo;
        else if (key == "g")
            real = &p.g;
        else if (key == "smallParticleShare")
            real = &p.smallParticleShare;
        else if (key == "seed")
        {
            long long v = 0;
            if (!parseInt(text, 0, 0xffffffffll, v))
            {
                error = "option seed=" + text + " is not an integer in [0, 4294967295]";
                return false;
            }
            p.seed = std::uint32_t(v);
            continue;
        }
        else
        {
            OSG_INFO << LC << "ignoring option " << token << std::endl;
            continue;
        }
        if (integer)
        {
            long long v = 0;
            if (!parseInt(text, 0, 1 << 30, v))
            {
                error = "option " + key + "=" + text + " is not an integer in [0, 2^30]";
                return false;
            }
            *integer = int(v);
        }
        else if (!parseDouble(text, *real))
        {
            error = "option " + key + "=" + text + " is not a finite number";
            return false;
        }
    }
    return true;
}
// Applies "time=<n>" and "levels=<n>" to the WRF options; other keys are left to other readers.
bool applyWrfOptions(const std::string& options, osgClouds::WrfOptions& o, std::string& error)
{
    std::istringstream in(options);
    std::string token;
    while (in >> token)
    {
        const std::size_t eq = token.find('=');
        if (eq == std::string::npos)
            continue;
        const std::string key = token.substr(0, eq), text = token.substr(eq + 1);
        long long v = 0;
        if (key == "time")
        {
            if (!parseInt(text, 0, 1 << 20, v))
            {
                error = "option time=" + text + " is not a time step index (an integer >= 0)";
                return false;
            }
            o.timeStep = int(v);
        }
        else if (key == "levels")
        {
            if (!parseInt(text, 0, 2048, v))
            {
                error = "option levels=" + text + " is not an integer in [0, 2048]";
                return false;
            }
            o.levels = int(v);
        }
    }
    return true;
}
} // namespace

class ReaderWriterClouds : public osgDB::ReaderWriter
{
public:
    ReaderWriterClouds()
    {
        supportsExtension("clouds", "osgClouds pseudo-loader: <source>.clouds (procedural.clouds)");
        supportsOption("seed=<n>", "procedural: seed of the field (default 1)");
        supportsOption("nx=<n> ny=<n> nz=<n>", "procedural: grid cells (default 400 400 50)");
        supportsOption("sizeX=<m> sizeY=<m> height=<m>", "procedural: extent in metres");
        supportsOption("cloudBase=<m> cloudTop=<m>", "procedural: cloud base and highest top, metres");
        supportsOption("coverage=<0..1>", "procedural: fraction of the sky covered");
        supportsOption("peakExtinction=<1/m>", "procedural: extinction inside the clouds");
        supportsOption("albedo=<0..1> g=<-1..1> smallParticleShare=<0..1>", "procedural: optics");
        supportsOption("time=<n>", "WRF (.nc.clouds): time step index (default 0)");
        supportsOption("levels=<n>", "WRF (.nc.clouds): uniform levels of the volume (default twice the model's)");
    }

    const char* className() const override { return "osgClouds volume pseudo-loader"; }

    ReadResult readObject(const std::string& fileName, const Options* options) const override
    {
        std::string ext = osgDB::getLowerCaseFileExtension(fileName);
        if (!acceptsExtension(ext))
            return ReadResult::FILE_NOT_HANDLED;

        std::string source = osgDB::getNameLessExtension(fileName);
        std::string sourceName = osgDB::getSimpleFileName(source);
        if (sourceName == "procedural" || sourceName.rfind("procedural.", 0) == 0)
            return readProcedural(fileName, options);

        std::string sourceExt = osgDB::getLowerCaseFileExtension(source);
        if (sourceExt == "nc")
            return readWrf(fileName, source, options);
        if (sourceExt == "vdb")
        {
            OSG_WARN << LC << fileName << ": no reader for ." << sourceExt << " volumes in this build"
                     << std::endl;
            return ReadResult("no reader for ." + sourceExt + " volumes in this build");
        }
        return ReadResult::FILE_NOT_HANDLED;
    }

    /** As a node (osgviewer, osgconv): a CloudNode holding the volume, with its defaults. */
    ReadResult readNode(const std::string& fileName, const Options* options) const override
    {
        ReadResult r = readObject(fileName, options);
        osgClouds::CloudVolume* volume = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
        if (!volume)
            return r;
        osg::ref_ptr<osgClouds::CloudNode> node = new osgClouds::CloudNode;
        node->setName(osgDB::getSimpleFileName(osgDB::getNameLessExtension(fileName)));
        node->setVolume(volume);
        return node.get();
    }

private:
    ReadResult readWrf(const std::string& fileName, const std::string& source, const Options* options) const
    {
        const std::string path = osgDB::findDataFile(source, options);
        if (path.empty())
        {
            OSG_WARN << LC << fileName << ": " << source << " not found" << std::endl;
            return ReadResult::FILE_NOT_FOUND;
        }
        osgClouds::WrfOptions o;
        std::string error;
        if (options && !applyWrfOptions(options->getOptionString(), o, error))
        {
            OSG_WARN << LC << fileName << ": " << error << std::endl;
            return ReadResult(fileName + ": " + error);
        }
        osgClouds::WrfReport report;
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::readWrf(path, o, report, error);
        if (!volume)
        {
            OSG_WARN << LC << error << std::endl;
            return ReadResult(error);
        }
        return volume.get();
    }

    ReadResult readProcedural(const std::string& fileName, const Options* options) const
    {
        osgClouds::ProceduralCumulusParams params;
        std::string error;
        if (options && !applyProceduralOptions(options->getOptionString(), params, error))
        {
            OSG_WARN << LC << fileName << ": " << error << std::endl;
            return ReadResult(fileName + ": " + error);
        }
        osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::makeProceduralCumulus(params, &error);
        if (!volume)
        {
            OSG_WARN << LC << fileName << ": " << error << std::endl;
            return ReadResult(fileName + ": " + error);
        }
        OSG_INFO << LC << fileName << ": procedural field " << params.nx << "x" << params.ny << "x"
                 << params.nz << ", seed " << params.seed << std::endl;
        return volume.get();
    }
};

REGISTER_OSGPLUGIN(clouds, ReaderWriterClouds)
