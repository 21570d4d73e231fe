/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudNode>
#include <osgClouds/VolumeFile>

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

} // namespace osgClouds
