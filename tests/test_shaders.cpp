// The embedded shaders and their OSG_FILE_PATH override: the build-time flattening
// (cmake/EmbedShaders.cmake) against the run-time one, overrides winning and being logged,
// unknown names and missing includes failing plainly.
#include <osgClouds/Shaders>

#include "render/EmbeddedShaders.h"

#include <osg/Notify>
#include <osgDB/Registry>

#include <gtest/gtest.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

using namespace osgClouds;

// tests/shader_fixtures, embedded by cmake/EmbedShaders.cmake into this test (tests/CMakeLists.txt).
namespace osgClouds
{
namespace shader_fixtures
{
extern const detail::EmbeddedShader kEmbeddedShaders[];
extern const std::size_t kEmbeddedShaderCount;
} // namespace shader_fixtures
} // namespace osgClouds

namespace
{
const std::string kShaderDir = std::string(OSGCLOUDS_SOURCE_DIR) + "/shaders";

std::string readFile(const std::string& path)
{
    std::ifstream in(path, std::ios::binary);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
}

void writeFile(const std::filesystem::path& path, const std::string& text)
{
    std::ofstream out(path, std::ios::binary);
    out << text;
}

// Collects what OSG's notify prints, for the duration of a test.
class CaptureNotify : public osg::NotifyHandler
{
public:
    void notify(osg::NotifySeverity severity, const char* message) override
    {
        (severity <= osg::WARN ? warnings : notices) += message;
    }
    std::string warnings, notices;
};

// Each test sets the data file path list it needs and captures notify; both are put back after.
class Shaders : public ::testing::Test
{
protected:
    void SetUp() override
    {
        _savedPath = osgDB::Registry::instance()->getDataFilePathList();
        _savedLevel = osg::getNotifyLevel();
        osgDB::Registry::instance()->getDataFilePathList().clear();
        _capture = new CaptureNotify;
        osg::setNotifyLevel(osg::NOTICE);
        osg::setNotifyHandler(_capture.get());
        const ::testing::TestInfo* info = ::testing::UnitTest::GetInstance()->current_test_info();
        _dir = std::filesystem::temp_directory_path() /
               ("osgclouds_test_shaders_" + std::string(info->name()) + "_" + std::to_string(::getpid()));
        std::filesystem::remove_all(_dir);
        std::filesystem::create_directories(_dir);
    }

    void TearDown() override
    {
        osg::setNotifyHandler(new osg::StandardNotifyHandler);
        osg::setNotifyLevel(_savedLevel);
        osgDB::Registry::instance()->setDataFilePathList(_savedPath);
        std::filesystem::remove_all(_dir);
    }

    void usePath(const std::string& dir) { osgDB::Registry::instance()->setDataFilePathList(dir); }

    osgDB::FilePathList _savedPath;
    osg::NotifySeverity _savedLevel = osg::NOTICE;
    osg::ref_ptr<CaptureNotify> _capture;
    std::filesystem::path _dir;
};
} // namespace

TEST_F(Shaders, EveryShaderFileIsEmbedded)
{
    std::vector<std::string> files;
    for (const auto& entry : std::filesystem::directory_iterator(kShaderDir))
    {
        const std::string ext = entry.path().extension().string();
        if (ext == ".glsl" || ext == ".vert" || ext == ".frag")
            files.push_back(entry.path().filename().string());
    }
    std::sort(files.begin(), files.end());
    EXPECT_EQ(shaderNames(), files);
    for (const char* name :
         {"clouds_optics.glsl", "clouds_hash.glsl", "clouds_raycast.vert", "clouds_raycast.frag",
          "clouds_shadow.glsl", "demo_sky.frag", "demo_sky.vert", "demo_terrain.frag", "demo_terrain.vert"})
        EXPECT_NE(std::find(files.begin(), files.end(), name), files.end()) << name;
}

// The build step and the run-time flattener agree to the character on every shipped file: the
// files of shaders/ read from the path (flattened at run time) equal the embedded copies
// (flattened by CMake when the library was built from these same files).
TEST_F(Shaders, EmbeddedTextEqualsTheFlattenedFile)
{
    usePath(kShaderDir);
    for (const std::string& name : shaderNames())
    {
        const std::string embedded = embeddedShaderSource(name);
        ASSERT_FALSE(embedded.empty()) << name;
        EXPECT_EQ(shaderSource(name), embedded) << name << ": rebuild the library after editing shaders/?";
        EXPECT_EQ(embedded.find("#pragma include"), std::string::npos) << name << " is not self-contained";
    }
    EXPECT_EQ(_capture->warnings, "");
}

// Independently of either flattener: the ray cast's copy holds both included files verbatim, each
// between its #line directives, and the lines of the file itself in order.
TEST_F(Shaders, FlattenedRayCastHoldsItsIncludesVerbatim)
{
    const std::string flat = embeddedShaderSource("clouds_raycast.frag");
    const std::string optics = readFile(kShaderDir + "/clouds_optics.glsl");
    const std::string hash = readFile(kShaderDir + "/clouds_hash.glsl");
    ASSERT_FALSE(optics.empty());
    ASSERT_FALSE(hash.empty());
    const std::size_t o =
        flat.find("// osgClouds: begin clouds_optics.glsl (source string 1)\n#line 1 1\n" + optics);
    const std::size_t h =
        flat.find("// osgClouds: begin clouds_hash.glsl (source string 2)\n#line 1 2\n" + hash);
    ASSERT_NE(o, std::string::npos);
    ASSERT_NE(h, std::string::npos);
    EXPECT_LT(o, h);
    EXPECT_EQ(flat.rfind("#version 330 compatibility\n", 0), 0u);

    // Removing the inserted blocks gives back the file with its two directive lines.
    const std::string file = readFile(kShaderDir + "/clouds_raycast.frag");
    const std::size_t first = file.find("#pragma include clouds_optics.glsl\n");
    ASSERT_NE(first, std::string::npos);
    const int line = int(std::count(file.begin(), file.begin() + std::ptrdiff_t(first), '\n')) + 1;
    EXPECT_NE(flat.find(hash + "#line " + std::to_string(line + 2) + " 0\n"), std::string::npos)
        << "the line after the second include resumes at line " << line + 2 << " of the file";
}

TEST_F(Shaders, OverrideOnTheDataPathWinsAndIsLogged)
{
    writeFile(_dir / "clouds_raycast.frag", "#version 330 compatibility\r\n// mine\r\nvoid main() {}\r\n");
    usePath(_dir.string());
    EXPECT_EQ(shaderSource("clouds_raycast.frag"), "#version 330 compatibility\n// mine\nvoid main() {}\n");
    EXPECT_NE(_capture->notices.find("[osgClouds::Shaders] using " + (_dir / "clouds_raycast.frag").string()),
              std::string::npos)
        << _capture->notices;
    // The embedded copy is still there, and without the path it is served again.
    EXPECT_NE(embeddedShaderSource("clouds_raycast.frag").find("cloudsClipToBox"), std::string::npos);
    usePath("");
    _capture->notices.clear();
    EXPECT_EQ(shaderSource("clouds_raycast.frag"), embeddedShaderSource("clouds_raycast.frag"));
    EXPECT_EQ(_capture->notices.find("using"), std::string::npos) << _capture->notices;
}

// An override of an included file alone reaches every shader that includes it; files the path
// does not have come from the embedded copies.
TEST_F(Shaders, OverrideOfAnIncludeReachesTheIncludingShader)
{
    writeFile(_dir / "clouds_hash.glsl", "uint cloudsHash32(uint v) { return v; } // overridden\n");
    usePath(_dir.string());
    const std::string flat = shaderSource("clouds_raycast.frag");
    EXPECT_NE(flat.find("#line 1 2\nuint cloudsHash32(uint v) { return v; } // overridden\n#line "),
              std::string::npos);
    EXPECT_NE(flat.find("phaseMixture"), std::string::npos) << "the optics come from the embedded copy";
    EXPECT_NE(_capture->notices.find("using " + (_dir / "clouds_hash.glsl").string()), std::string::npos);
    EXPECT_EQ(_capture->warnings, "");
}

// A shader may include a file twice or include itself: each file is included once.
TEST_F(Shaders, EachFileIsIncludedOnce)
{
    writeFile(_dir / "twice.frag",
              "a\n#pragma include clouds_hash.glsl\n  #  pragma   include\tclouds_hash.glsl \n"
              "#pragma include twice.frag\nb");
    usePath(_dir.string());
    const std::string flat = shaderSource("twice.frag");
    const std::string hash = embeddedShaderSource("clouds_hash.glsl");
    EXPECT_EQ(flat, "a\n// osgClouds: begin clouds_hash.glsl (source string 1)\n#line 1 1\n" + hash +
                        "#line 3 0\n// osgClouds: clouds_hash.glsl is already included above\n"
                        "// osgClouds: twice.frag is already included above\nb\n");
}

// The build step on the flattener's edge cases (nested, repeated and self includes, whitespace in
// the directive, look-alike lines, an empty file, a file without a final newline, text that CMake
// would mangle if it ever treated it as a list, and the generator's own raw-string delimiters in
// the text) agrees with the run-time flattener to the character.
TEST_F(Shaders, BuildStepAndRunTimeFlattenTheEdgeCasesAlike)
{
    const std::string dir = OSGCLOUDS_SHADER_FIXTURES;
    usePath(dir);
    ASSERT_EQ(shader_fixtures::kEmbeddedShaderCount, 4u);
    for (std::size_t i = 0; i < shader_fixtures::kEmbeddedShaderCount; ++i)
    {
        const detail::EmbeddedShader& e = shader_fixtures::kEmbeddedShaders[i];
        std::string raw, flat;
        for (std::size_t c = 0; c < e.rawChunks; ++c)
            raw += e.raw[c];
        for (std::size_t c = 0; c < e.flatChunks; ++c)
            flat += e.flat[c];
        EXPECT_EQ(raw, readFile(dir + "/" + e.name)) << e.name;
        EXPECT_EQ(shaderSource(e.name), flat) << e.name;
    }
    EXPECT_EQ(_capture->warnings, "");

    // What the rules say for the main fixture, spelled out.
    const std::string leaf = "// No newline at the end of this file.\nfloat leaf() { return 1.0; }\n";
    const std::string expected =
        "#version 330 compatibility\n"
        "// Edge cases of the shader flattener (cmake/EmbedShaders.cmake and "
        "plugin/osgClouds/render/Shaders.cpp);\n"
        "// test_shaders holds the build-time and the run-time result of this directory to each other.\n"
        "// osgClouds: begin fixture_nested.glsl (source string 1)\n#line 1 1\n"
        "// Includes the leaf, which the including shader then includes again.\n"
        "// osgClouds: begin fixture_leaf.glsl (source string 2)\n#line 1 2\n" +
        leaf +
        "#line 3 1\n"
        "float nested() { return leaf(); }\n"
        "#line 5 0\n"
        "// osgClouds: fixture_leaf.glsl is already included above\n"
        "// osgClouds: fixture_main.frag is already included above\n"
        "// osgClouds: begin fixture_empty.glsl (source string 3)\n#line 1 3\n#line 8 0\n"
        "// #pragma include fixture_leaf.glsl\n"
        "#pragma include\n"
        "#pragma includes fixture_leaf.glsl\n"
        "#pragma include fixture_leaf.glsl trailing\n"
        "float a[2]; vec2 b = vec2(1.0, 2.0); // ; [ ] ${NOT_A_CMAKE_VARIABLE} @ONLY@ \\ \"quoted\"\n"
        "#define LONG_MACRO(x) \\\n"
        "    (x)\n"
        "// The raw-string delimiters the generator tries first: )osgc\" and )osgc1\"\n"
        "\n"
        "void main() {}\n";
    EXPECT_EQ(shaderSource("fixture_main.frag"), expected);
}

TEST_F(Shaders, UnknownNameGivesEmptyStringAndWarning)
{
    usePath(_dir.string());
    EXPECT_EQ(shaderSource("clouds_no_such_shader.frag"), "");
    EXPECT_NE(_capture->warnings.find("no shader 'clouds_no_such_shader.frag'"), std::string::npos)
        << _capture->warnings;
    EXPECT_EQ(shaderSource(""), "");
    EXPECT_EQ(embeddedShaderSource("clouds_no_such_shader.frag"), "");
}

// A missing include is not dropped silently: its line becomes an #error naming it, which fails the
// compile with that message (test_glsl_raycast compiles one), and a warning is logged.
TEST_F(Shaders, MissingIncludeBecomesAnErrorLine)
{
    writeFile(_dir / "broken.frag",
              "#version 330 compatibility\n// two\n#pragma include clouds_missing.glsl\n"
              "void main() {}\n");
    usePath(_dir.string());
    const std::string flat = shaderSource("broken.frag");
    EXPECT_EQ(flat,
              "#version 330 compatibility\n// two\n"
              "#error osgClouds: cannot find the include 'clouds_missing.glsl' (from broken.frag line 3)\n"
              "void main() {}\n");
    EXPECT_NE(
        _capture->warnings.find("cannot find the include 'clouds_missing.glsl' (from broken.frag line 3)"),
        std::string::npos)
        << _capture->warnings;
}

// Lines that only look like the directive stay as they are.
TEST_F(Shaders, OnlyWholeDirectiveLinesAreDirectives)
{
    const std::string text = "// #pragma include clouds_hash.glsl\n#pragma include\n#pragma include a b\n"
                             "#pragma includes x\n#pragma import_defines(A)\n";
    writeFile(_dir / "lookalike.frag", text);
    usePath(_dir.string());
    EXPECT_EQ(shaderSource("lookalike.frag"), text);
    EXPECT_EQ(_capture->warnings, "");
}
