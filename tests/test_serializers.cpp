// The node kit's osgDB serializers: a CloudNode with its volume and every setting through .osgt
// and .osgb and back, equal; a damaged volume in a file is refused, not read.
#include <osgClouds/CloudNode>
#include <osgClouds/CloudVolumeSequence>

#include "support/TestScenes.h"

#include <osgClouds/WrfReader>

#include <osgDB/ReadFile>
#include <osgDB/Registry>
#include <osgDB/WriteFile>

#include <gtest/gtest.h>

#include <fstream>
#include <functional>
#include <numeric>
#include <sstream>
#include <string>

using namespace osgClouds;

namespace
{
osg::ref_ptr<CloudNode> configuredNode()
{
    osg::ref_ptr<CloudNode> node = new CloudNode;
    node->setName("storm");
    // Non-uniform levels, so the level boundaries are part of what must come back.
    osg::ref_ptr<CloudVolume> base = testscenes::smallCloudVolume();
    node->setVolume(
        testscenes::withGrid(*base, testscenes::withNonUniformLevels(base->getGrid(), 2000.0)).get());
    node->setSunDirection(osg::Vec3d(0.3, -0.2, 0.9));
    CloudMode mode;
    EXPECT_TRUE(CloudMode::preset("cvvr", mode));
    mode.lightModel.downsample = 2;
    mode.lightModel.seed = 7;
    mode.renderSettings.steps = 300;
    mode.renderSettings.stepCells = 0.75;
    mode.renderSettings.ambient = 0.25;
    mode.renderSettings.jitterSeed = 99;
    mode.effects.sceneDepth = false;
    mode.effects.inCloud = false;
    node->setMode(mode);
    node->setHaze(3.912 / 40000.0, osg::Vec3d(0.6, 0.7, 0.85), 1700.0);
    RenderSettings detailed = node->getRenderSettings();
    detailed.detailStrength = 0.75;
    detailed.detailScale = 1500.0;
    node->setRenderSettings(detailed);
    return node;
}

void expectSame(const CloudNode& a, const CloudNode& b, const std::string& what)
{
    SCOPED_TRACE(what);
    EXPECT_EQ(a.getName(), b.getName());
    EXPECT_EQ(a.getSunDirection(), b.getSunDirection());
    EXPECT_TRUE(a.getLightModel() == b.getLightModel());
    const RenderSettings &s = a.getRenderSettings(), &t = b.getRenderSettings();
    EXPECT_EQ(s.steps, t.steps);
    EXPECT_EQ(s.stepCells, t.stepCells);
    EXPECT_EQ(s.skipEmpty, t.skipEmpty);
    EXPECT_EQ(s.skipBlock, t.skipBlock);
    EXPECT_EQ(s.tightBounds, t.tightBounds);
    EXPECT_EQ(s.jitter, t.jitter);
    EXPECT_EQ(s.jitterSeed, t.jitterSeed);
    EXPECT_EQ(s.earlyExitTransmittance, t.earlyExitTransmittance);
    EXPECT_EQ(s.ambient, t.ambient);
    EXPECT_EQ(a.getHazeDensity(), b.getHazeDensity());
    EXPECT_EQ(a.getHazeColor(), b.getHazeColor());
    EXPECT_EQ(a.getHazeScaleHeight(), b.getHazeScaleHeight());
    EXPECT_EQ(s.detailStrength, t.detailStrength);
    EXPECT_EQ(s.detailScale, t.detailScale);
    EXPECT_TRUE(a.getEffects() == b.getEffects());
    ASSERT_NE(b.getVolume(), nullptr);
    const CloudVolume &v = *a.getVolume(), &w = *b.getVolume();
    EXPECT_EQ(v.getGrid().nx, w.getGrid().nx);
    EXPECT_EQ(v.getGrid().nz, w.getGrid().nz);
    EXPECT_EQ(v.getGrid().origin, w.getGrid().origin);
    EXPECT_EQ(v.getGrid().zLevels, w.getGrid().zLevels);
    EXPECT_EQ(v.getLobes().count, w.getLobes().count);
    EXPECT_EQ(v.getLobes().param, w.getLobes().param);
    EXPECT_EQ(v.getMaxExtinction(), w.getMaxExtinction());
    EXPECT_EQ(v.getExtinction(), w.getExtinction());
    EXPECT_EQ(v.getAlbedo(), w.getAlbedo());
    EXPECT_EQ(v.getPhaseWeights(), w.getPhaseWeights());
}
} // namespace

TEST(Serializers, ACloudNodeRoundTripsThroughOsgtAndOsgb)
{
    osg::ref_ptr<CloudNode> node = configuredNode();
    for (const char* ext : {"osgt", "osgb"})
    {
        const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/cloudnode." + ext;
        ASSERT_TRUE(osgDB::writeNodeFile(*node, path)) << path;
        osg::ref_ptr<osg::Node> read = osgDB::readRefNodeFile(path);
        ASSERT_TRUE(read.valid()) << path;
        osg::ref_ptr<CloudNode> back = dynamic_cast<CloudNode*>(read.get());
        ASSERT_TRUE(back.valid()) << "read back as " << read->className();
        expectSame(*node, *back, ext);
    }
}

TEST(Serializers, ADamagedVolumeIsRefused)
{
    // The text file with one extinction value made negative: REJECT refuses the volume, so the
    // read fails instead of giving a repaired or a wrong one.
    osg::ref_ptr<CloudNode> node = configuredNode();
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/damaged.osgt";
    ASSERT_TRUE(osgDB::writeNodeFile(*node, path));
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    std::string s = text.str();
    // The first extinction array follows the lobes; put a minus sign on a value inside it.
    const std::size_t fields = s.find("Fields");
    ASSERT_NE(fields, std::string::npos);
    std::size_t at = fields;
    for (int brackets = 0; brackets < 2 && at != std::string::npos; ++brackets)
        at = s.find('{', at + 1); // the zLevels array, then the extinction array
    ASSERT_NE(at, std::string::npos);
    const std::size_t value = s.find_first_of("0123456789", at);
    s.insert(value, "-1");
    std::ofstream(path) << s;
    // The read fails, with the reason: not a node without its clouds (osgconv wrote that and
    // exited 0).
    osgDB::ReaderWriter::ReadResult r = osgDB::Registry::instance()->readNode(path, nullptr);
    EXPECT_FALSE(r.validNode());
    EXPECT_NE(r.message().find("osgClouds::CloudVolume refused (a damaged file): "), std::string::npos)
        << r.message();
    EXPECT_NE(r.message().find("negative"), std::string::npos) << r.message();
}

namespace
{
/** The text of a written .osgt of configuredNode() with edit applied, written to name. */
std::string damagedFile(const std::string& name, const std::function<void(std::string&)>& edit)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    EXPECT_TRUE(osgDB::writeNodeFile(*configuredNode(), path));
    std::ifstream in(path);
    std::stringstream text;
    text << in.rdbuf();
    std::string s = text.str();
    edit(s);
    std::ofstream(path) << s;
    return path;
}
} // namespace

TEST(Serializers, AnAbsurdGridOrArrayCountFailsTheReadWithTheReason)
{
    const std::string grid = damagedFile("absurd_grid.osgt",
                                         [](std::string& s)
                                         {
                                             const std::size_t at = s.find("Fields");
                                             ASSERT_NE(at, std::string::npos);
                                             const std::size_t end = s.find('\n', at);
                                             s.replace(at, end - at, "Fields 100000 100000 100000");
                                         });
    osgDB::ReaderWriter::ReadResult r = osgDB::Registry::instance()->readNode(grid, nullptr);
    EXPECT_FALSE(r.validNode());
    EXPECT_NE(r.message().find("a grid of 100000 x 100000 x 100000 cells"), std::string::npos) << r.message();

    const std::string count = damagedFile("absurd_count.osgt",
                                          [](std::string& s)
                                          {
                                              // The extinction array's count: the second array after Fields.
                                              std::size_t at = s.find("Fields");
                                              for (int arrays = 0; arrays < 2; ++arrays)
                                                  at = s.find('{', at + 1);
                                              ASSERT_NE(at, std::string::npos);
                                              std::size_t start = s.rfind(' ', at - 2) + 1;
                                              s.replace(start, at - 1 - start, "999999999");
                                          });
    r = osgDB::Registry::instance()->readNode(count, nullptr);
    EXPECT_FALSE(r.validNode());
    EXPECT_NE(r.message().find("an array of 999999999 values where at most"), std::string::npos)
        << r.message();
}

TEST(Serializers, FormatsThatCannotHoldCloudsAreRefused)
{
    // .osg wrote 0 bytes and .ive a bare Group, both "successfully"; .osgx was written but read
    // back with the node's defaults: refused with the reason, in a group too, and a bare volume.
    osg::ref_ptr<CloudNode> node = configuredNode();
    osg::ref_ptr<osg::Group> group = new osg::Group;
    group->addChild(node.get());
    for (const char* ext : {"osg", "ive", "osgx"})
    {
        const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/refused." + ext;
        for (osg::Node* n : {static_cast<osg::Node*>(node.get()), static_cast<osg::Node*>(group.get())})
        {
            osgDB::ReaderWriter::WriteResult w = osgDB::Registry::instance()->writeNode(*n, path, nullptr);
            EXPECT_FALSE(w.success()) << ext;
            EXPECT_NE(w.message().find(std::string(".") + ext + " cannot hold a CloudNode"),
                      std::string::npos)
                << w.message();
        }
        osgDB::ReaderWriter::WriteResult v =
            osgDB::Registry::instance()->writeObject(*node->getVolume(), path, nullptr);
        EXPECT_FALSE(v.success()) << ext;
        EXPECT_NE(v.message().find("cannot hold an osgClouds::CloudVolume"), std::string::npos)
            << v.message();
    }
    // A graph without clouds still goes to .osg.
    osg::ref_ptr<osg::Group> plain = new osg::Group;
    EXPECT_TRUE(osgDB::writeNodeFile(*plain, std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/plain.osg"));
}

TEST(Serializers, ThePluginsNodeKeepsItsModeThroughOsgt)
{
    osgDB::Registry::instance()->getLibraryFilePathList().push_front(OSGCLOUDS_PLUGIN_PARENT_DIR);
    osg::ref_ptr<osgDB::Options> o = new osgDB::Options("nx=16 ny=12 nz=6");
    osg::ref_ptr<CloudNode> node =
        dynamic_cast<CloudNode*>(osgDB::readRefNodeFile("procedural.clouds", o.get()).get());
    ASSERT_TRUE(node.valid());
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/plugin_node.osgt";
    ASSERT_TRUE(osgDB::writeNodeFile(*node, path));
    osg::ref_ptr<CloudNode> back = dynamic_cast<CloudNode*>(osgDB::readRefNodeFile(path).get());
    ASSERT_TRUE(back.valid());
    CloudMode preset;
    ASSERT_TRUE(CloudMode::preset("default", preset));
    EXPECT_TRUE(back->getLightModel() == preset.lightModel);
    EXPECT_TRUE(back->getEffects() == preset.effects);
    EXPECT_EQ(back->getRenderSettings().steps, preset.renderSettings.steps);
    EXPECT_EQ(back->getRenderSettings().stepCells, preset.renderSettings.stepCells);
    EXPECT_EQ(back->getRenderSettings().msOctaves, preset.renderSettings.msOctaves);
    EXPECT_EQ(back->getRenderSettings().ambient, preset.renderSettings.ambient);
    EXPECT_EQ(back->getRenderSettings().skipEmpty, preset.renderSettings.skipEmpty);
}

TEST(Serializers, TheWrfSampleAsANodeRoundTripsThroughOsgt)
{
    // What osgconv wrfout.nc.clouds wrfout.osgt does, in this process (Osgconv.RoundTripWrf_* runs
    // the osgconv binary itself): the plugin reads the file as a CloudNode, osgDB writes it with
    // these serializers, and the file read back holds a volume equal to the reader's, value for
    // value, and a default node's settings.
    osgDB::Registry::instance()->getLibraryFilePathList().push_front(OSGCLOUDS_PLUGIN_PARENT_DIR);
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    osg::ref_ptr<osg::Node> loaded = osgDB::readRefNodeFile(wrf + ".clouds");
    ASSERT_TRUE(loaded.valid()) << "the WRF sample through the plugin (tests/data)";
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/wrf_sample.osgt";
    ASSERT_TRUE(osgDB::writeNodeFile(*loaded, path));
    osg::ref_ptr<osg::Node> read = osgDB::readRefNodeFile(path);
    ASSERT_TRUE(read.valid()) << path;
    osg::ref_ptr<CloudNode> node = dynamic_cast<CloudNode*>(read.get());
    ASSERT_TRUE(node.valid()) << read->className();
    ASSERT_NE(node->getVolume(), nullptr);
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> direct = readWrf(wrf, WrfOptions(), report, error);
    ASSERT_TRUE(direct.valid()) << error;
    const CloudVolume& v = *node->getVolume();
    EXPECT_EQ(v.getGrid().nx, direct->getGrid().nx);
    EXPECT_EQ(v.getGrid().nz, direct->getGrid().nz);
    EXPECT_EQ(v.getGrid().origin, direct->getGrid().origin);
    EXPECT_EQ(v.getGrid().zLevels, direct->getGrid().zLevels);
    EXPECT_EQ(v.getMaxExtinction(), direct->getMaxExtinction());
    EXPECT_EQ(v.getExtinction(), direct->getExtinction());
    EXPECT_EQ(v.getPhaseWeights(), direct->getPhaseWeights());
    // The plugin's node is in the default mode, and the file keeps it.
    CloudMode preset;
    ASSERT_TRUE(CloudMode::preset("default", preset));
    EXPECT_TRUE(node->getLightModel() == preset.lightModel);
    EXPECT_TRUE(node->getEffects() == preset.effects);
    EXPECT_EQ(node->getRenderSettings().msOctaves, preset.renderSettings.msOctaves);
}

TEST(Serializers, AnAnimatedWeatherNodeRoundTripsWithItsSequence)
{
    // time=all: the node plays all time steps through a CloudWeatherCallback; written and read
    // back, the callback, its settings and every step (time and values) are there.
    osgDB::Registry::instance()->getLibraryFilePathList().push_front(OSGCLOUDS_PLUGIN_PARENT_DIR);
    const std::string wrf = std::string(OSGCLOUDS_TEST_DATA_DIR) + "/wrfout_salem_d01_cropped.nc";
    osg::ref_ptr<osgDB::Options> options = new osgDB::Options("time=all weatherSpeed=120 levels=20");
    osg::ref_ptr<osg::Node> loaded = osgDB::readRefNodeFile(wrf + ".clouds", options.get());
    ASSERT_TRUE(loaded.valid()) << "the WRF sample through the plugin (tests/data)";
    CloudWeatherCallback* original = dynamic_cast<CloudWeatherCallback*>(loaded->getUpdateCallback());
    ASSERT_NE(original, nullptr);
    original->setUpdateInterval(300.0);
    original->setStartTime(3600.0);
    for (const char* ext : {"osgt", "osgb"})
    {
        const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/wrf_weather." + ext;
        ASSERT_TRUE(osgDB::writeNodeFile(*loaded, path)) << path;
        osg::ref_ptr<osg::Node> read = osgDB::readRefNodeFile(path);
        ASSERT_TRUE(read.valid()) << path;
        CloudWeatherCallback* weather = dynamic_cast<CloudWeatherCallback*>(read->getUpdateCallback());
        ASSERT_NE(weather, nullptr) << ext;
        EXPECT_EQ(weather->getSpeed(), 120.0);
        EXPECT_EQ(weather->getStartTime(), 3600.0);
        EXPECT_EQ(weather->getUpdateInterval(), 300.0);
        const CloudVolumeSequence* a = original->getSequence();
        const CloudVolumeSequence* b = weather->getSequence();
        ASSERT_NE(b, nullptr) << ext;
        ASSERT_EQ(b->getNumSteps(), a->getNumSteps()) << ext;
        for (unsigned i = 0; i < a->getNumSteps(); ++i)
        {
            EXPECT_EQ(b->getTime(i), a->getTime(i));
            EXPECT_EQ(b->getStep(i)->getExtinction(), a->getStep(i)->getExtinction()) << ext << " step " << i;
            EXPECT_EQ(b->getStep(i)->getGrid().zLevels, a->getStep(i)->getGrid().zLevels);
        }
    }
}
