// The osgdb_clouds plugin: the .clouds pseudo-loader and its options, from the build tree.
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolume>

#include <osgDB/ReadFile>
#include <osgDB/Registry>

#include <gtest/gtest.h>

namespace
{
class Plugin : public ::testing::Test
{
protected:
    static void SetUpTestSuite()
    {
        osgDB::Registry::instance()->getLibraryFilePathList().push_front(OSGCLOUDS_PLUGIN_PARENT_DIR);
    }

    osgDB::ReaderWriter::ReadResult read(const std::string& file, const std::string& options)
    {
        osg::ref_ptr<osgDB::Options> o = new osgDB::Options(options);
        return osgDB::Registry::instance()->readObject(file, o.get());
    }
};
} // namespace

TEST_F(Plugin, IsFoundAndAcceptsTheExtension)
{
    osgDB::ReaderWriter* rw = osgDB::Registry::instance()->getReaderWriterForExtension("clouds");
    ASSERT_NE(rw, nullptr) << "osgdb_clouds not found under " << OSGCLOUDS_PLUGIN_PARENT_DIR;
    EXPECT_TRUE(rw->acceptsExtension("clouds"));
}

TEST_F(Plugin, ReadsTheProceduralFieldWithOptions)
{
    osgDB::ReaderWriter::ReadResult r = read("procedural.clouds", "nx=12 ny=10 nz=6 seed=9 coverage=0.5");
    ASSERT_TRUE(r.success()) << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> v = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getGrid().nx, 12);
    EXPECT_EQ(v->getGrid().ny, 10);
    EXPECT_EQ(v->getGrid().nz, 6);
    // Same options, same seed: the same field.
    osgDB::ReaderWriter::ReadResult again = read("procedural.clouds", "nx=12 ny=10 nz=6 seed=9 coverage=0.5");
    osg::ref_ptr<osgClouds::CloudVolume> w = dynamic_cast<osgClouds::CloudVolume*>(again.getObject());
    ASSERT_TRUE(w.valid());
    EXPECT_EQ(v->getExtinction(), w->getExtinction());
}

TEST_F(Plugin, BadOptionValuesAreErrorsNamingTheOption)
{
    for (const char* opts :
         {"nx=abc", "coverage=nan", "seed=-4", "nx=12x", "peakExtinction=1e999", "coverage=2"})
    {
        osgDB::ReaderWriter::ReadResult r = read("procedural.clouds", opts);
        EXPECT_EQ(r.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE) << opts;
        std::string key = std::string(opts).substr(0, std::string(opts).find('='));
        EXPECT_NE(r.message().find(key), std::string::npos) << opts << ": " << r.message();
    }
}

TEST_F(Plugin, SourcesWithoutAReaderAreRefusedPlainly)
{
    osgDB::ReaderWriter::ReadResult vdb = read("cloud.vdb.clouds", "");
    EXPECT_EQ(vdb.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(vdb.message().find(".vdb"), std::string::npos) << vdb.message();
    osgDB::ReaderWriter::ReadResult other = read("something.else.clouds", "");
    EXPECT_FALSE(other.success());
}

TEST_F(Plugin, ReadsWrfOutput)
{
    const std::string wrf = std::string(OSGCLOUDS_SHARED_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    osgDB::ReaderWriter::ReadResult r = read(wrf + ".clouds", "time=1 levels=30");
    ASSERT_TRUE(r.success()) << "the WRF sample (../shared/data): " << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> v = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getGrid().nz, 30);
    EXPECT_EQ(v->getGrid().nx, 10);

    // Not there: FILE_NOT_FOUND; a bad option: the option named; not WRF: the reader's error.
    EXPECT_EQ(read("/nonexistent/storm.nc.clouds", "").status(), osgDB::ReaderWriter::ReadResult::FILE_NOT_FOUND);
    osgDB::ReaderWriter::ReadResult bad = read(wrf + ".clouds", "time=soon");
    EXPECT_EQ(bad.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(bad.message().find("time=soon"), std::string::npos) << bad.message();
    osgDB::ReaderWriter::ReadResult late = read(wrf + ".clouds", "time=7");
    EXPECT_EQ(late.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(late.message().find("time step 7"), std::string::npos) << late.message();
}

TEST_F(Plugin, ReadAsANodeItIsACloudNode)
{
    // osgviewer and osgconv read nodes: the plugin gives a CloudNode holding the volume.
    osg::ref_ptr<osgDB::Options> o = new osgDB::Options("nx=20 ny=20 nz=8");
    osgDB::ReaderWriter::ReadResult r = osgDB::Registry::instance()->readNode("procedural.clouds", o.get());
    ASSERT_TRUE(r.success()) << r.message();
    osgClouds::CloudNode* node = dynamic_cast<osgClouds::CloudNode*>(r.getNode());
    ASSERT_NE(node, nullptr);
    ASSERT_NE(node->getVolume(), nullptr);
    EXPECT_EQ(node->getVolume()->getGrid().nx, 20);
}
