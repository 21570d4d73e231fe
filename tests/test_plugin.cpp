// The osgdb_clouds plugin: the .clouds pseudo-loader and its options, from the build tree.
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolume>
#include <osgClouds/CloudVolumeSequence>
#include <osgClouds/VolumeFile>

#include <osgDB/ReadFile>
#include <osgDB/Registry>

#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>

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
    EXPECT_EQ(read("/nonexistent/cloud.vdb.clouds", "").status(),
              osgDB::ReaderWriter::ReadResult::FILE_NOT_FOUND);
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
        EXPECT_NE(e.message().find(std::string(bad) == "grid=temperature" ? "temperature" : bad),
                  std::string::npos)
            << bad << ": " << e.message();
    }
}

TEST_F(Plugin, AHostileVdbIsAnErrorInTheHostWhichGoesOn)
{
    // A file on which OpenVDB 10 overflows a heap buffer (tests/fuzz/dependency-findings): read
    // through the plugin as a host does, OpenVDB runs in the reader process, so the host gets an
    // error (under ASan too, where the overflow aborts that process) and reads on.
    const std::string finding =
        std::string(OSGCLOUDS_SOURCE_DIR) +
        "/tests/fuzz/dependency-findings/fuzz_vdb/openvdb-bloscFromStream-heap-overflow";
    const std::string hostile = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/plugin_hostile.vdb";
    {
        std::ifstream in(finding, std::ios::binary);
        ASSERT_TRUE(in.good()) << finding;
        std::ofstream(hostile, std::ios::binary) << in.rdbuf();
    }
    osgDB::ReaderWriter::ReadResult r = read(hostile + ".clouds", "");
    if (!r.success())
    {
        EXPECT_EQ(r.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
        EXPECT_NE(r.message().find(hostile), std::string::npos) << r.message();
        EXPECT_NE(r.message().find("OpenVDB"), std::string::npos) << r.message();
    }
    const std::string vdb = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wdas_cloud_sixteenth.vdb";
    osgDB::ReaderWriter::ReadResult good = read(vdb + ".clouds", "downsample=2");
    EXPECT_TRUE(good.success()) << "after the hostile file: " << good.message();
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
    osg::ref_ptr<osgClouds::CloudVolumeSequence> seq =
        dynamic_cast<osgClouds::CloudVolumeSequence*>(all.getObject());
    ASSERT_TRUE(seq.valid()) << "time=all read as an object is the sequence";
    ASSERT_EQ(seq->getNumSteps(), 4u);
    osg::ref_ptr<const osgClouds::CloudVolume> expected = seq->atStep(1.5);
    EXPECT_EQ(mid->getExtinction(), expected->getExtinction());
    EXPECT_EQ(read(wrf + ".clouds", "time=3.5").status(),
              osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);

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
    EXPECT_EQ(read("/nonexistent/storm.nc.clouds", "").status(),
              osgDB::ReaderWriter::ReadResult::FILE_NOT_FOUND);
    osgDB::ReaderWriter::ReadResult bad = read(wrf + ".clouds", "time=soon");
    EXPECT_EQ(bad.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(bad.message().find("time=soon"), std::string::npos) << bad.message();
    // Species: only cloud water has less optical depth than all five; an unknown one is an error.
    osgDB::ReaderWriter::ReadResult water = read(wrf + ".clouds", "time=1 levels=30 species=QCLOUD");
    ASSERT_TRUE(water.success()) << water.message();
    osg::ref_ptr<osgClouds::CloudVolume> w = dynamic_cast<osgClouds::CloudVolume*>(water.getObject());
    ASSERT_TRUE(w.valid());
    // Optical depth summed over the columns (each read spans its own height: compare depths).
    auto depth = [](const osgClouds::CloudVolume& volume)
    {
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

namespace
{
bool sameMode(const osgClouds::CloudNode& node, const osgClouds::CloudMode& mode)
{
    const osgClouds::RenderSettings &s = node.getRenderSettings(), &m = mode.renderSettings;
    return node.getLightModel() == mode.lightModel && node.getEffects() == mode.effects &&
           s.steps == m.steps && s.stepCells == m.stepCells && s.skipEmpty == m.skipEmpty &&
           s.tightBounds == m.tightBounds && s.jitter == m.jitter && s.ambient == m.ambient &&
           s.msOctaves == m.msOctaves && s.earlyExitTransmittance == m.earlyExitTransmittance;
}
} // namespace

TEST_F(Plugin, TheNodeIsInTheDefaultModeOrTheOneModeNames)
{
    // The README's first example: the node as the plugin gives it draws the kit's own lighting
    // (a bare CloudNode's settings are the 128-step march without the octaves: near black).
    osgClouds::CloudMode preset;
    ASSERT_TRUE(osgClouds::CloudMode::preset("default", preset));
    osg::ref_ptr<osgDB::Options> o = new osgDB::Options("nx=16 ny=12 nz=6");
    osg::ref_ptr<osgClouds::CloudNode> node =
        dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile("procedural.clouds", o.get()).get());
    ASSERT_TRUE(node.valid());
    EXPECT_TRUE(sameMode(*node, preset))
        << "steps " << node->getRenderSettings().steps << ", octaves " << node->getRenderSettings().msOctaves;
    osg::ref_ptr<osgClouds::CloudNode> bare = new osgClouds::CloudNode;
    EXPECT_FALSE(sameMode(*bare, preset)) << "the test must tell the preset from a bare node";
    // The same through readObject, as osgconv reads, and for a WRF file.
    osg::ref_ptr<osgClouds::CloudNode> asObject =
        dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefObjectFile("procedural.clouds", o.get()).get());
    ASSERT_TRUE(asObject.valid());
    EXPECT_TRUE(sameMode(*asObject, preset));
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc.clouds";
    for (const char* time : {"time=1", "time=all"})
    {
        osg::ref_ptr<osgDB::Options> w = new osgDB::Options(time);
        osg::ref_ptr<osgClouds::CloudNode> weather =
            dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile(wrf, w.get()).get());
        ASSERT_TRUE(weather.valid()) << time;
        EXPECT_TRUE(sameMode(*weather, preset)) << time;
    }
    // mode= names any preset; an unknown one is refused, naming the presets.
    for (const std::string& name : osgClouds::CloudMode::presetNames())
    {
        osgClouds::CloudMode m;
        ASSERT_TRUE(osgClouds::CloudMode::preset(name, m));
        osg::ref_ptr<osgDB::Options> p = new osgDB::Options("nx=16 ny=12 nz=6 mode=" + name);
        osg::ref_ptr<osgClouds::CloudNode> n =
            dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile("procedural.clouds", p.get()).get());
        ASSERT_TRUE(n.valid()) << name;
        EXPECT_TRUE(sameMode(*n, m)) << name;
    }
    osgDB::ReaderWriter::ReadResult bad = read("procedural.clouds", "mode=fast");
    EXPECT_EQ(bad.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(bad.message().find("mode=fast is not a mode: naive, default, octaves, rtrc, cvvr, paper"),
              std::string::npos)
        << bad.message();
}

// detail= and detailScale= give the node its sub-grid detail, for every source; out of range they
// are refused by name.
TEST_F(Plugin, TheNodeTakesItsDetailFromTheOptions)
{
    osg::ref_ptr<osgDB::Options> o =
        new osgDB::Options("nx=16 ny=12 nz=6 mode=paper detail=0.5 detailScale=3000");
    osg::ref_ptr<osgClouds::CloudNode> node =
        dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile("procedural.clouds", o.get()).get());
    ASSERT_TRUE(node.valid());
    EXPECT_EQ(node->getRenderSettings().detailStrength, 0.5);
    EXPECT_EQ(node->getRenderSettings().detailScale, 3000.0);
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc.clouds";
    osg::ref_ptr<osgDB::Options> w = new osgDB::Options("detail=1");
    osg::ref_ptr<osgClouds::CloudNode> weather =
        dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile(wrf, w.get()).get());
    ASSERT_TRUE(weather.valid());
    EXPECT_EQ(weather->getRenderSettings().detailStrength, 1.0);
    // Without the option: none.
    osg::ref_ptr<osgDB::Options> plain = new osgDB::Options("nx=16 ny=12 nz=6");
    osg::ref_ptr<osgClouds::CloudNode> none =
        dynamic_cast<osgClouds::CloudNode*>(osgDB::readRefNodeFile("procedural.clouds", plain.get()).get());
    ASSERT_TRUE(none.valid());
    EXPECT_EQ(none->getRenderSettings().detailStrength, 0.0);
    for (const char* bad : {"detail=1.5", "detail=-0.1", "detailScale=0", "detail=nan"})
    {
        osgDB::ReaderWriter::ReadResult r = read("procedural.clouds", bad);
        EXPECT_EQ(r.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE) << bad;
        EXPECT_NE(r.message().find(std::string(bad)), std::string::npos) << r.message();
    }
}

TEST_F(Plugin, UnknownAndRepeatedOptionsAreRefusedNamingTheKnownOnes)
{
    osgDB::ReaderWriter::ReadResult foo = read("procedural.clouds", "nx=8 ny=8 nz=4 foo=bar");
    EXPECT_EQ(foo.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(foo.message().find("foo=bar: procedural.clouds has no option 'foo' (its options: nx, ny, nz,"),
              std::string::npos)
        << foo.message();
    EXPECT_NE(foo.message().find("seed, mode, detail, detailScale)"), std::string::npos) << foo.message();
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc.clouds";
    osgDB::ReaderWriter::ReadResult unknown = read(wrf, "time=1 colour=red");
    EXPECT_NE(
        unknown.message().find("a WRF file (.nc.clouds) has no option 'colour' (its options: time, levels,"),
        std::string::npos)
        << unknown.message();
    // One string serves every file osgviewer reads, and osgconv hands it to the writer: another
    // source's keys and OSG's format options are left to them.
    EXPECT_TRUE(read("procedural.clouds", "nx=8 ny=8 nz=4 time=1").success());
    EXPECT_TRUE(read(wrf, "seed=3 time=1 Compressor=zlib WriteImageHint=IncludeData").success());
    // A key of its own given twice is still refused.
    EXPECT_FALSE(read(wrf, "time=1 time=2").success());
    osgDB::ReaderWriter::ReadResult twice = read("procedural.clouds", "nx=8 ny=8 nz=4 nx=16");
    EXPECT_EQ(twice.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(twice.message().find("option nx=16: 'nx' is given more than once"), std::string::npos)
        << twice.message();
    // Bare words are other plugins' flags and pass.
    EXPECT_TRUE(read("procedural.clouds", "nx=8 ny=8 nz=4 noTriStripPolygons").success());
}

TEST_F(Plugin, TheProceduralFieldIsHeldToTheMemoryBudgetBeforeAllocating)
{
    // 4096 x 4096 x 16 cells need 4 GB; with a 500 MB budget the read is refused at once.
    setenv("OSGCLOUDS_VOLUME_BUDGET_MB", "500", 1);
    osgDB::ReaderWriter::ReadResult r = read("procedural.clouds", "nx=4096 ny=4096 nz=16");
    unsetenv("OSGCLOUDS_VOLUME_BUDGET_MB");
    EXPECT_EQ(r.status(), osgDB::ReaderWriter::ReadResult::ERROR_IN_READING_FILE);
    EXPECT_NE(r.message().find("4096 x 4096 x 16 cells need 4096 MB, over the memory budget of 500 MB"),
              std::string::npos)
        << r.message();
}

TEST_F(Plugin, WrfFractionalTimeIsTheSameEverywhere)
{
    // The plugin's time=1.5 and readWrfAtTime (what osgclouds_bench info --time 1.5 reads) agree.
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    osgDB::ReaderWriter::ReadResult r = read(wrf + ".clouds", "time=1.5");
    ASSERT_TRUE(r.success()) << r.message();
    osg::ref_ptr<osgClouds::CloudVolume> plugin = dynamic_cast<osgClouds::CloudVolume*>(r.getObject());
    osgClouds::WrfReport report;
    std::string error;
    osg::ref_ptr<osgClouds::CloudVolume> direct =
        osgClouds::readWrfAtTime(wrf, osgClouds::WrfOptions(), 1.5, report, error);
    ASSERT_TRUE(plugin.valid() && direct.valid()) << error;
    EXPECT_EQ(plugin->getExtinction(), direct->getExtinction());
    EXPECT_FALSE(osgClouds::readWrfAtTime(wrf, osgClouds::WrfOptions(), -0.5, report, error).valid());
    EXPECT_NE(error.find("time -0.5 is not a time step index"), std::string::npos) << error;
}
