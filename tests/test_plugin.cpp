// The osgdb_clouds plugin: the .clouds pseudo-loader and its options, from the build tree.
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolume>
#include <osgClouds/CloudVolumeSequence>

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
        // "volume": readObject gives the bare volume (it gives a CloudNode otherwise).
        osg::ref_ptr<osgDB::Options> o = new osgDB::Options("volume " + options);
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

TEST_F(Plugin, UnknownSourcesAreNotHandledAndMissingFilesNotFound)
{
    osgDB::ReaderWriter::ReadResult other = read("something.else.clouds", "");
    EXPECT_FALSE(other.success());
    EXPECT_EQ(read("/nonexistent/cloud.vdb.clouds", "").status(), osgDB::ReaderWriter::ReadResult::FILE_NOT_FOUND);
}

TEST_F(Plugin, ReadsOpenVdbWithOptions)
{
    const std::string vdb = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wdas_cloud_sixteenth.vdb";
    osgDB::ReaderWriter::ReadResult r =
        read(vdb + ".clouds", "downsample=2 extinctionScale=0.02 metresPerUnit=5 baseAltitude=1500 up=z");
    ASSERT_TRUE(r.success()) << "Disney's cloud (tests/data): " << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> v = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getGrid().nx, 63);
    EXPECT_EQ(v->getGrid().ny, 43);
    EXPECT_EQ(v->getGrid().nz, 77);
    EXPECT_NEAR(v->getGrid().dx, 2.0 * 5.0 * 10.0 / 3.0, 1e-6);
    EXPECT_DOUBLE_EQ(v->getGrid().origin.z(), 1500.0);
    EXPECT_LE(v->getMaxExtinction(), 0.02f);
    for (const char* bad : {"downsample=0", "up=x", "extinctionScale=-1", "grid=temperature"})
    {
        osgDB::ReaderWriter::ReadResult e = read(vdb + ".clouds", bad);
        EXPECT_EQ(e.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE) << bad;
        EXPECT_NE(e.message().find(std::string(bad) == "grid=temperature" ? "temperature" : bad), std::string::npos)
            << bad << ": " << e.message();
    }
}

TEST_F(Plugin, WrfTimeStepsInterpolatedOrPlayed)
{
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    // A fractional step: the interpolated volume, on the grid of all steps.
    osgDB::ReaderWriter::ReadResult r = read(wrf + ".clouds", "time=1.5");
    ASSERT_TRUE(r.success()) << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> mid = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    ASSERT_TRUE(mid.valid());
    osgDB::ReaderWriter::ReadResult all = read(wrf + ".clouds", "time=all");
    ASSERT_TRUE(all.success()) << all.message();
    osg::ref_ptr<osgClouds::CloudVolumeSequence> seq = dynamic_cast<osgClouds::CloudVolumeSequence*>(all.getObject());
    ASSERT_TRUE(seq.valid()) << "time=all read as an object is the sequence";
    ASSERT_EQ(seq->getNumSteps(), 4u);
    osg::ref_ptr<const osgClouds::CloudVolume> expected = seq->atStep(1.5);
    EXPECT_EQ(mid->getExtinction(), expected->getExtinction());
    EXPECT_EQ(read(wrf + ".clouds", "time=3.5").status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);

    // As a node, time=all plays the weather: a CloudNode with a CloudWeatherCallback.
    osg::ref_ptr<osgDB::Options> o = new osgDB::Options("time=all weatherSpeed=600");
    osg::ref_ptr<osg::Node> node = osgDB::readRefNodeFile(wrf + ".clouds", o.get());
    osgClouds::CloudNode* clouds = dynamic_cast<osgClouds::CloudNode*>(node.get());
    ASSERT_NE(clouds, nullptr);
    osgClouds::CloudWeatherCallback* weather =
        dynamic_cast<osgClouds::CloudWeatherCallback*>(clouds->getUpdateCallback());
    ASSERT_NE(weather, nullptr);
    EXPECT_DOUBLE_EQ(weather->getSpeed(), 600.0);
    EXPECT_EQ(weather->getSequence()->getNumSteps(), 4u);
    EXPECT_EQ(clouds->getVolume(), weather->getSequence()->getStep(0));
}

TEST_F(Plugin, ReadAsAnObjectItIsACloudNodeAsOsgconvNeeds)
{
    // osgconv 3.6.5 reads with readObjectFile and writes only nodes and images: without the
    // option "volume" the object is the CloudNode, which it converts and writes.
    osg::ref_ptr<osgDB::Options> o = new osgDB::Options("nx=16 ny=12 nz=6 seed=4");
    osg::ref_ptr<osg::Object> object = osgDB::readRefObjectFile("procedural.clouds", o.get());
    ASSERT_TRUE(object.valid());
    osg::Node* node = object->asNode();
    ASSERT_NE(node, nullptr);
    osgClouds::CloudNode* clouds = dynamic_cast<osgClouds::CloudNode*>(node);
    ASSERT_NE(clouds, nullptr);
    ASSERT_NE(clouds->getVolume(), nullptr);
    EXPECT_EQ(clouds->getVolume()->getGrid().nx, 16);
    EXPECT_EQ(clouds->getName(), "procedural");
}

TEST_F(Plugin, ReadsWrfOutput)
{
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    osgDB::ReaderWriter::ReadResult r = read(wrf + ".clouds", "time=1 levels=30");
    ASSERT_TRUE(r.success()) << "the WRF sample (tests/data): " << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> v = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    ASSERT_TRUE(v.valid());
    EXPECT_EQ(v->getGrid().nz, 30);
    EXPECT_EQ(v->getGrid().nx, 10);

    // Not there: FILE_NOT_FOUND; a bad option: the option named; not WRF: the reader's error.
    EXPECT_EQ(read("/nonexistent/storm.nc.clouds", "").status(), osgDB::ReaderWriter::ReadResult::FILE_NOT_FOUND);
    osgDB::ReaderWriter::ReadResult bad = read(wrf + ".clouds", "time=soon");
    EXPECT_EQ(bad.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(bad.message().find("time=soon"), std::string::npos) << bad.message();
    // Species: only cloud water has less optical depth than all five; an unknown one is an error.
    osgDB::ReaderWriter::ReadResult water = read(wrf + ".clouds", "time=1 levels=30 species=QCLOUD");
    ASSERT_TRUE(water.success()) << water.message();
    osg::ref_ptr<osgClouds::CloudVolume> w = dynamic_cast<osgClouds::CloudVolume*>(water.getObject());
    ASSERT_TRUE(w.valid());
    // Optical depth summed over the columns (each read spans its own height: compare depths).
    auto depth = [](const osgClouds::CloudVolume& volume) {
        double tau = 0.0;
        const osgClouds::VolumeGrid& g = volume.getGrid();
        for (std::size_t c = 0; c < volume.getExtinction().size(); ++c)
            tau += double(volume.getExtinction()[c]) * g.dz(int(c / (std::size_t(g.nx) * std::size_t(g.ny))));
        return tau;
    };
    const double all = depth(*v), qcloud = depth(*w);
    EXPECT_GT(qcloud, 0.0);
    EXPECT_LT(qcloud, all);
    osgDB::ReaderWriter::ReadResult hail = read(wrf + ".clouds", "species=QCLOUD,QHAIL");
    EXPECT_EQ(hail.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(hail.message().find("species=QCLOUD,QHAIL"), std::string::npos) << hail.message();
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
