/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// osgDB serializers of the node kit, so that a CloudNode with its settings and its volume goes
// through .osgt and .osgb (osgconv storm.nc.clouds storm.osgt, then osgviewer storm.osgt). They
// live in libosgClouds: osgDB looks for the wrappers of "osgClouds::..." in the node kit's own
// library first, which a program that reads such a file loads by name.
//
// CloudVolume: the grid (cells, origin, dx, dy, the level boundaries), the lobes, and the fields
// (extinction, albedo, lobe weights), validated again on reading (CloudVolume::assignFields,
// REJECT: a damaged file is refused, not repaired: the read fails with the reason, through
// InputStream::throwException, so osgconv and readNodeFile report it rather than a node without
// its clouds). CloudNode: the volume, the sun, the light
// model, the view-pass settings and the effects, each a list of values in a fixed order.
// CloudVolumeSequence: its steps' times and volumes. CloudWeatherCallback (a CloudNode's update
// callback playing a sequence): the sequence, speed, start time and update interval.
// CloudWeatherCallback derives from osg::Object virtually (through osg::Callback): the serializers
// cast with dynamic_cast, as OSG's own callback wrappers do. The macro is read by the serializer
// templates, so it is set before their header.
#undef OBJECT_CAST
#define OBJECT_CAST dynamic_cast

#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolume>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/LightVolume>

#include <osg/Notify>
#include <osgDB/InputStream>
#include <osgDB/ObjectWrapper>
#include <osgDB/OutputStream>
#include <osgDB/FileNameUtils>
#include <osgDB/Registry>
#include <osg/NodeVisitor>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <vector>

namespace
{
using namespace osgClouds;

// Floating-point values go through text exactly: the text format writes numbers with 6 digits
// unless told otherwise and parses them with its own (not correctly rounded) routine, so in text
// each value is a string of 9 (float) or 17 (double) significant digits, read back by strtod; in
// binary it is the value itself.
template <class T> void writeReal(osgDB::OutputStream& os, T v)
{
    if (os.isBinary())
    {
        os << v;
        return;
    }
    char text[40];
    std::snprintf(text, sizeof(text), "%.*g", sizeof(T) == 4 ? 9 : 17, double(v));
    os << std::string(text);
}

template <class T> void readReal(osgDB::InputStream& is, T& v)
{
    if (is.isBinary())
    {
        is >> v;
        return;
    }
    std::string text;
    is >> text;
    char* end = nullptr;
    const double d = std::strtod(text.c_str(), &end);
    v = (end && *end == 0 && !text.empty()) ? T(d) : std::numeric_limits<T>::quiet_NaN();
}

template <class T> void writeValues(osgDB::OutputStream& os, const std::vector<T>& v)
{
    os << static_cast<unsigned int>(v.size()) << os.BEGIN_BRACKET << std::endl;
    for (std::size_t i = 0; i < v.size(); ++i)
    {
        writeReal(os, v[i]);
        if (i % 8 == 7)
            os << std::endl;
    }
    os << os.END_BRACKET << std::endl;
}

template <class T> bool readValues(osgDB::InputStream& is, std::vector<T>& v, unsigned int limit)
{
    unsigned int n = 0;
    is >> n >> is.BEGIN_BRACKET;
    if (n > limit)
    {
        is.throwException("osgClouds::CloudVolume: an array of " + std::to_string(n) +
                          " values where at most " + std::to_string(limit) +
                          " fit the grid (a damaged file)");
        return false;
    }
    v.resize(n);
    for (unsigned int i = 0; i < n && !is.getException(); ++i) // a damaged count ends at the failure
        readReal(is, v[i]);
    is >> is.END_BRACKET;
    return !is.getException();
}

bool checkFields(const CloudVolume&)
{
    return true;
}

bool writeFields(osgDB::OutputStream& os, const CloudVolume& v)
{
    const VolumeGrid& g = v.getGrid();
    os << g.nx << g.ny << g.nz << std::endl;
    writeReal(os, g.origin.x());
    writeReal(os, g.origin.y());
    writeReal(os, g.origin.z());
    writeReal(os, g.dx);
    writeReal(os, g.dy);
    os << std::endl;
    writeValues(os, g.zLevels);
    const PhaseLobes& l = v.getLobes();
    os << l.count << l.kind[0] << l.kind[1] << l.kind[2] << l.kind[3] << std::endl;
    for (int i = 0; i < 4; ++i)
        writeReal(os, l.param[i]);
    os << std::endl;
    writeValues(os, v.getExtinction());
    writeValues(os, v.getAlbedo());
    writeValues(os, v.getPhaseWeights());
    return true;
}

bool readFields(osgDB::InputStream& is, CloudVolume& v)
{
    CloudVolume::Fields f;
    is >> f.grid.nx >> f.grid.ny >> f.grid.nz;
    readReal(is, f.grid.origin.x());
    readReal(is, f.grid.origin.y());
    readReal(is, f.grid.origin.z());
    readReal(is, f.grid.dx);
    readReal(is, f.grid.dy);
    if (is.getException())
        return false;
    if (f.grid.nx < 0 || f.grid.ny < 0 || f.grid.nz < 0 || f.grid.nx > 65536 || f.grid.ny > 65536 ||
        f.grid.nz > 65536)
    {
        is.throwException("osgClouds::CloudVolume: a grid of " + std::to_string(f.grid.nx) + " x " +
                          std::to_string(f.grid.ny) + " x " + std::to_string(f.grid.nz) +
                          " cells (each in [0, 65536]; a damaged file)");
        return false;
    }
    const unsigned long long cells = (unsigned long long)f.grid.nx * f.grid.ny * f.grid.nz;
    const unsigned int limit = cells * 4 < 0xffffffffull ? unsigned(cells * 4) : 0xffffffffu;
    if (!readValues(is, f.grid.zLevels, unsigned(f.grid.nz) + 1))
        return false;
    is >> f.lobes.count >> f.lobes.kind[0] >> f.lobes.kind[1] >> f.lobes.kind[2] >> f.lobes.kind[3];
    for (int i = 0; i < 4; ++i)
        readReal(is, f.lobes.param[i]);
    if (!readValues(is, f.extinction, limit) || !readValues(is, f.albedo, limit) ||
        !readValues(is, f.phaseWeights, limit))
        return false;
    CloudVolume::Report report;
    if (!v.assignFields(std::move(f), CloudVolume::REJECT, report))
    {
        is.throwException("osgClouds::CloudVolume refused (a damaged file): " + report.error);
        return false;
    }
    return true;
}

bool checkVolume(const CloudNode&)
{
    return true;
}

bool writeVolume(osgDB::OutputStream& os, const CloudNode& node)
{
    os << os.BEGIN_BRACKET << std::endl;
    // An empty volume (no cells) is written as none: its grid could not be read back.
    const CloudVolume* volume = node.getVolume();
    os.writeObject(volume && volume->getGrid().voxelCount() > 0 ? volume : nullptr);
    os << os.END_BRACKET << std::endl;
    return true;
}

bool readVolume(osgDB::InputStream& is, CloudNode& node)
{
    is >> is.BEGIN_BRACKET;
    osg::ref_ptr<osg::Object> object = is.readObject();
    is >> is.END_BRACKET;
    if (is.getException())
        return false;
    CloudVolume* volume = dynamic_cast<CloudVolume*>(object.get());
    // A volume whose fields were refused has failed the read already; one that is not a
    // CloudVolume at all fails it here. A node written without a volume (NULL) reads as one.
    if (object.valid() && (!volume || volume->getGrid().voxelCount() == 0))
    {
        is.throwException("osgClouds::CloudNode " + node.getName() +
                          ": its volume could not be read (a damaged file)");
        return false;
    }
    node.setVolume(volume);
    return true;
}

bool checkSunDirection(const CloudNode&)
{
    return true;
}

bool writeSunDirection(osgDB::OutputStream& os, const CloudNode& node)
{
    for (int i = 0; i < 3; ++i)
        writeReal(os, node.getSunDirection()[i]);
    os << std::endl;
    return true;
}

bool readSunDirection(osgDB::InputStream& is, CloudNode& node)
{
    osg::Vec3d sun;
    for (int i = 0; i < 3; ++i)
        readReal(is, sun[i]);
    node.setSunDirection(sun); // refused (and logged) when not usable
    return true;
}

bool checkLightModel(const CloudNode&)
{
    return true;
}

bool writeLightModel(osgDB::OutputStream& os, const CloudNode& node)
{
    const LightModel& m = node.getLightModel();
    os << int(m.mode) << m.sampler << m.directions;
    writeReal(os, m.coneHalfAngleDeg);
    writeReal(os, m.forwardSolidAngle);
    os << m.downsample << m.seed << m.threads << std::endl;
    return true;
}

bool readLightModel(osgDB::InputStream& is, CloudNode& node)
{
    LightModel m;
    int mode = 0;
    is >> mode >> m.sampler >> m.directions;
    readReal(is, m.coneHalfAngleDeg);
    readReal(is, m.forwardSolidAngle);
    is >> m.downsample >> m.seed >> m.threads;
    if (mode < LightModel::SINGLE || mode > LightModel::CONE)
        return false;
    m.mode = LightModel::Mode(mode);
    node.setLightModel(m); // refused (and logged) when invalid: the node keeps its default
    return true;
}

// The light model's photons of scattered light: a property of their own, so that a text file
// written before them (matched by property name) still reads, with the node's default.
bool checkScatteredLight(const CloudNode&)
{
    return true;
}

bool writeScatteredLight(osgDB::OutputStream& os, const CloudNode& node)
{
    const LightModel& m = node.getLightModel();
    os << m.photons << m.photonDownsample << m.photonSeed << m.photonSmoothing
       << node.getRenderSettings().scatteredEvery << std::endl;
    return true;
}

bool readScatteredLight(osgDB::InputStream& is, CloudNode& node)
{
    LightModel m = node.getLightModel();
    RenderSettings s = node.getRenderSettings();
    is >> m.photons >> m.photonDownsample >> m.photonSeed >> m.photonSmoothing >> s.scatteredEvery;
    node.setLightModel(m); // refused (and logged) when invalid
    node.setRenderSettings(s);
    return true;
}

bool checkRenderSettings(const CloudNode&)
{
    return true;
}

bool writeRenderSettings(osgDB::OutputStream& os, const CloudNode& node)
{
    const RenderSettings& s = node.getRenderSettings();
    os << s.steps;
    writeReal(os, s.stepCells);
    os << s.skipEmpty << s.skipBlock << s.skipZeroSamples << s.tightBounds << s.jitter << s.jitterSeed;
    writeReal(os, s.earlyExitTransmittance);
    writeReal(os, s.ambient);
    os << s.threads << s.msOctaves;
    writeReal(os, s.msEnergy);
    writeReal(os, s.msExtinction);
    writeReal(os, s.msAnisotropy);
    os << std::endl;
    return true;
}

bool readRenderSettings(osgDB::InputStream& is, CloudNode& node)
{
    RenderSettings s; // its haze is not taken: the Haze property's
    is >> s.steps;
    readReal(is, s.stepCells);
    is >> s.skipEmpty >> s.skipBlock >> s.skipZeroSamples >> s.tightBounds >> s.jitter >> s.jitterSeed;
    readReal(is, s.earlyExitTransmittance);
    readReal(is, s.ambient);
    is >> s.threads >> s.msOctaves;
    readReal(is, s.msEnergy);
    readReal(is, s.msExtinction);
    readReal(is, s.msAnisotropy);
    node.setRenderSettings(s); // refused (and logged) when invalid
    return true;
}

// The sub-grid detail (RenderSettings::detailStrength, detailScale): a property of its own after
// the haze, so that a text file written before it still reads, without detail.
bool checkDetail(const CloudNode&)
{
    return true;
}

bool writeDetail(osgDB::OutputStream& os, const CloudNode& node)
{
    writeReal(os, node.getRenderSettings().detailStrength);
    writeReal(os, node.getRenderSettings().detailScale);
    os << std::endl;
    return true;
}

bool readDetail(osgDB::InputStream& is, CloudNode& node)
{
    RenderSettings s = node.getRenderSettings();
    readReal(is, s.detailStrength);
    readReal(is, s.detailScale);
    node.setRenderSettings(s); // refused (and logged) when invalid
    return true;
}

// The haze (CloudNode::setHaze): a property of its own after the others, so that a text file written
// before it still reads, without haze.
bool checkHaze(const CloudNode&)
{
    return true;
}

bool writeHaze(osgDB::OutputStream& os, const CloudNode& node)
{
    writeReal(os, node.getHazeDensity());
    for (int i = 0; i < 3; ++i)
        writeReal(os, node.getHazeColor()[i]);
    writeReal(os, node.getHazeScaleHeight());
    os << std::endl;
    return true;
}

bool readHaze(osgDB::InputStream& is, CloudNode& node)
{
    double density = 0.0, scaleHeight = 0.0;
    osg::Vec3d color;
    readReal(is, density);
    for (int i = 0; i < 3; ++i)
        readReal(is, color[i]);
    readReal(is, scaleHeight);
    node.setHaze(density, color, scaleHeight); // refused (and logged) when not usable
    return true;
}

bool checkEffects(const CloudNode&)
{
    return true;
}

bool writeEffects(osgDB::OutputStream& os, const CloudNode& node)
{
    const CloudEffects& e = node.getEffects();
    os << e.multipleScattering << int(e.phase) << e.ambientSky << e.jitter << e.inCloud << e.sceneDepth
       << std::endl;
    return true;
}

bool readEffects(osgDB::InputStream& is, CloudNode& node)
{
    CloudEffects e;
    int phase = 0;
    is >> e.multipleScattering >> phase >> e.ambientSky >> e.jitter >> e.inCloud >> e.sceneDepth;
    if (phase < CloudEffects::PHASE_VOLUME || phase > CloudEffects::PHASE_RAYLEIGH_SCHLICK)
        return false;
    e.phase = CloudEffects::Phase(phase);
    node.setEffects(e);
    return true;
}

// CloudVolumeSequence: the number of steps, then each step's time and volume.
bool checkSteps(const CloudVolumeSequence&)
{
    return true;
}

bool writeSteps(osgDB::OutputStream& os, const CloudVolumeSequence& sequence)
{
    os << sequence.getNumSteps() << os.BEGIN_BRACKET << std::endl;
    for (unsigned int i = 0; i < sequence.getNumSteps(); ++i)
    {
        writeReal(os, sequence.getTime(i));
        os.writeObject(sequence.getStep(i));
    }
    os << os.END_BRACKET << std::endl;
    return true;
}

bool readSteps(osgDB::InputStream& is, CloudVolumeSequence& sequence)
{
    unsigned int n = 0;
    is >> n >> is.BEGIN_BRACKET;
    for (unsigned int i = 0; i < n && !is.getException(); ++i) // a damaged count ends at the failure
    {
        double t = 0.0;
        readReal(is, t);
        osg::ref_ptr<osg::Object> object = is.readObject();
        CloudVolume* volume = dynamic_cast<CloudVolume*>(object.get());
        std::string error;
        // A refused step (damaged fields, another grid, a time out of order) fails the read.
        if (is.getException())
            return false;
        if (!volume || volume->getGrid().voxelCount() == 0 || !sequence.addStep(t, volume, error))
        {
            is.throwException("osgClouds::CloudVolumeSequence " + sequence.getName() + ": step " +
                              std::to_string(i) + " could not be read" + (error.empty() ? "" : ": ") + error);
            return false;
        }
    }
    is >> is.END_BRACKET;
    return true;
}

// CloudWeatherCallback: the sequence, and speed, start time and update interval in seconds.
bool checkWeather(const CloudWeatherCallback&)
{
    return true;
}

bool writeWeather(osgDB::OutputStream& os, const CloudWeatherCallback& weather)
{
    os << os.BEGIN_BRACKET << std::endl;
    os.writeObject(weather.getSequence());
    writeReal(os, weather.getSpeed());
    writeReal(os, weather.getStartTime());
    writeReal(os, weather.getUpdateInterval());
    os << std::endl << os.END_BRACKET << std::endl;
    return true;
}

bool readWeather(osgDB::InputStream& is, CloudWeatherCallback& weather)
{
    is >> is.BEGIN_BRACKET;
    osg::ref_ptr<osg::Object> object = is.readObject();
    double speed = 1.0, start = 0.0, interval = 60.0;
    readReal(is, speed);
    readReal(is, start);
    readReal(is, interval);
    is >> is.END_BRACKET;
    weather.setSequence(dynamic_cast<CloudVolumeSequence*>(object.get()));
    if (std::isfinite(speed) && speed >= 0.0)
        weather.setSpeed(speed);
    if (std::isfinite(start))
        weather.setStartTime(start);
    if (std::isfinite(interval) && interval >= 0.0)
        weather.setUpdateInterval(interval);
    return true;
}
} // namespace

namespace
{
// OSG's older formats (.osg through its dotosg wrappers, .ive through its own node list) know no
// osgClouds class: a CloudNode became an empty .osg file or a plain Group in .ive, and the write
// "succeeded"; .osgx (XML) is written but its reader loses the node's values. Registry::writeNode/writeObject
// (what osgconv and osgDB::writeNodeFile call) go through this callback first: a graph holding clouds is
// refused in those formats with the reason; everything else goes on to the callback that was set before, or
// to the Registry.
class FindClouds : public osg::NodeVisitor
{
public:
    FindClouds() : osg::NodeVisitor(TRAVERSE_ALL_CHILDREN)
    {
        setNodeMaskOverride(~0u); // hidden nodes are written too
    }
    void apply(osg::Group& group) override
    {
        if (dynamic_cast<CloudNode*>(&group))
            found = true;
        else
            traverse(group);
    }
    bool found = false;
};

class RefuseFormatsWithoutClouds : public osgDB::Registry::WriteFileCallback
{
public:
    explicit RefuseFormatsWithoutClouds(osgDB::Registry::WriteFileCallback* next) : _next(next) {}

    /** Why object cannot go to fileName's format (empty when it can): the format keeps no clouds
     *  and the object is clouds (a bare volume or sequence) or a graph holding a CloudNode. The
     *  format is looked at first, so a write to .osgt or .osgb walks no graph. */
    static std::string refusal(const osg::Object& object, const std::string& fileName)
    {
        const std::string ext = osgDB::getLowerCaseFileExtension(fileName);
        std::string why;
        if (ext == "osg" || ext == "ive")
            why = "OSG's ." + ext + " writer knows no osgClouds class and would write the clouds as nothing";
        else if (ext == "osgx")
            why = "OSG's XML reader does not read back what these serializers write: the node came back "
                  "with its defaults and without its volume";
        else
            return std::string();
        std::string what;
        if (const osg::Node* node = dynamic_cast<const osg::Node*>(&object))
        {
            if (!holdsClouds(*node))
                return std::string();
            what = "a CloudNode";
        }
        else if (dynamic_cast<const CloudVolume*>(&object) ||
                 dynamic_cast<const CloudVolumeSequence*>(&object))
            what = std::string("an ") + object.libraryName() + "::" + object.className();
        else
            return std::string();
        const std::string message = fileName + ": ." + ext + " cannot hold " + what + " (" + why +
                                    "); write .osgt or .osgb, which keep the clouds";
        OSG_WARN << "[osgClouds] " << message << std::endl;
        return message;
    }

    osgDB::ReaderWriter::WriteResult writeObject(const osg::Object& object, const std::string& fileName,
                                                 const osgDB::Options* options) override
    {
        const std::string why = refusal(object, fileName);
        if (!why.empty())
            return osgDB::ReaderWriter::WriteResult(why);
        return _next.valid()
                   ? _next->writeObject(object, fileName, options)
                   : osgDB::Registry::instance()->writeObjectImplementation(object, fileName, options);
    }

    osgDB::ReaderWriter::WriteResult writeNode(const osg::Node& node, const std::string& fileName,
                                               const osgDB::Options* options) override
    {
        const std::string why = refusal(node, fileName);
        if (!why.empty())
            return osgDB::ReaderWriter::WriteResult(why);
        return _next.valid() ? _next->writeNode(node, fileName, options)
                             : osgDB::Registry::instance()->writeNodeImplementation(node, fileName, options);
    }

    static bool holdsClouds(const osg::Node& node)
    {
        FindClouds find;
        const_cast<osg::Node&>(node).accept(find);
        return find.found;
    }

    osgDB::Registry::WriteFileCallback* next() const { return _next.get(); }

protected:
    osg::ref_ptr<osgDB::Registry::WriteFileCallback> _next;
};

// Installed while the library is loaded; on unloading, the callback that was there before is put
// back (the Registry outlives the library, and must not keep code that is gone).
struct InstallWriteGuard
{
    InstallWriteGuard()
    {
        osgDB::Registry* registry = osgDB::Registry::instance();
        guard = new RefuseFormatsWithoutClouds(registry->getWriteFileCallback());
        registry->setWriteFileCallback(guard.get());
    }
    ~InstallWriteGuard()
    {
        osgDB::Registry* registry = osgDB::Registry::instance(false);
        if (registry && registry->getWriteFileCallback() == guard.get())
            registry->setWriteFileCallback(guard->next());
    }
    osg::ref_ptr<RefuseFormatsWithoutClouds> guard;
} installWriteGuard;
} // namespace

// One wrapper per namespace: the registration macro declares its class at the enclosing scope.
namespace volumeWrapper
{
REGISTER_OBJECT_WRAPPER(osgClouds_CloudVolume, new osgClouds::CloudVolume, osgClouds::CloudVolume,
                        "osg::Object osgClouds::CloudVolume")
{
    ADD_USER_SERIALIZER(Fields);
}
} // namespace volumeWrapper

namespace nodeWrapper
{
REGISTER_OBJECT_WRAPPER(osgClouds_CloudNode, new osgClouds::CloudNode, osgClouds::CloudNode,
                        "osg::Object osg::Node osg::Group osgClouds::CloudNode")
{
    ADD_USER_SERIALIZER(Volume);
    ADD_USER_SERIALIZER(SunDirection);
    ADD_USER_SERIALIZER(LightModel);
    ADD_USER_SERIALIZER(RenderSettings);
    ADD_USER_SERIALIZER(Effects);
    ADD_USER_SERIALIZER(ScatteredLight);
    ADD_USER_SERIALIZER(Haze);
    ADD_USER_SERIALIZER(Detail);
}
} // namespace nodeWrapper

namespace sequenceWrapper
{
REGISTER_OBJECT_WRAPPER(osgClouds_CloudVolumeSequence, new osgClouds::CloudVolumeSequence,
                        osgClouds::CloudVolumeSequence, "osg::Object osgClouds::CloudVolumeSequence")
{
    ADD_USER_SERIALIZER(Steps);
}
} // namespace sequenceWrapper

namespace weatherWrapper
{
REGISTER_OBJECT_WRAPPER(osgClouds_CloudWeatherCallback, new osgClouds::CloudWeatherCallback,
                        osgClouds::CloudWeatherCallback,
                        "osg::Object osg::Callback osg::NodeCallback osgClouds::CloudWeatherCallback")
{
    ADD_USER_SERIALIZER(Weather);
}
} // namespace weatherWrapper
