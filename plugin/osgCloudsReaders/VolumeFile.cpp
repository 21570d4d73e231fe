/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudNode>
#include <osgClouds/VolumeFile>
#include <osgClouds/CloudVolumeSequence>

#include <cmath>
#include <sstream>

#include <osgDB/FileNameUtils>
#include <osgDB/Options>
#include <osgDB/ReadFile>

namespace osgClouds
{

osg::ref_ptr<const CloudVolume> readVolumeFile(const std::string& path, std::string& error,
                                               const WrfOptions& wrfOptions, WrfReport* wrfReport,
                                               VdbReport* vdbReport)
{
    const std::string ext = osgDB::getLowerCaseFileExtension(path);
    if (ext == "nc")
    {
        WrfReport report;
        return readWrf(path, wrfOptions, wrfReport ? *wrfReport : report, error).get();
    }
    if (ext == "vdb")
    {
        VdbReport report;
        return readVdb(path, VdbOptions(), vdbReport ? *vdbReport : report, error).get();
    }
    // Through osgDB: a .clouds source as the bare volume, a scene file's CloudNode as its volume.
    osg::ref_ptr<osgDB::Options> bare = new osgDB::Options("volume");
    osg::ref_ptr<osg::Object> object = osgDB::readRefObjectFile(path, bare.get());
    osg::ref_ptr<const CloudVolume> volume = dynamic_cast<CloudVolume*>(object.get());
    if (const CloudNode* node = dynamic_cast<CloudNode*>(object.get()))
        volume = node->getVolume();
    if (!volume)
        error = "cannot read " + path + " as a cloud volume (or a scene file holding a CloudNode)";
    return volume;
}

osg::ref_ptr<CloudVolume> readWrfAtTime(const std::string& path, const WrfOptions& options, double time,
                                        WrfReport& report, std::string& error)
{
    std::ostringstream asked;
    asked << time;
    if (!(std::isfinite(time) && time >= 0.0 && time <= double(1 << 20)))
    {
        error = "WRF file " + path + ": time " + asked.str() + " is not a time step index >= 0";
        return nullptr;
    }
    if (time == std::floor(time))
    {
        WrfOptions o = options;
        o.timeStep = int(time);
        return readWrf(path, o, report, error);
    }
    osg::ref_ptr<CloudVolumeSequence> sequence = readWrfSequence(path, options, report, error);
    if (!sequence)
        return nullptr;
    const unsigned steps = sequence->getNumSteps();
    if (time > double(steps) - 1.0)
    {
        error = "WRF file " + path + ": time step " + asked.str() + " asked for, the file has " +
                std::to_string(steps) + " (0.." + std::to_string(steps ? steps - 1 : 0) + ")";
        return nullptr;
    }
    const unsigned a = unsigned(std::floor(time));
    osg::ref_ptr<CloudVolume> between =
        interpolateVolumes(*sequence->getStep(a), *sequence->getStep(a + 1), time - double(a), error);
    if (!between)
        error = "WRF file " + path + ": " + error;
    return between;
}

} // namespace osgClouds
