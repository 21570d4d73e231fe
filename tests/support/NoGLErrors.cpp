// Linked into every test program that renders through the headless harness: the run fails when
// any frame of any harness raised a GL error that its test did not take back on purpose
// (HeadlessViewer::resetGLErrors), whether or not the test looked.
#include <headless/HeadlessViewer.h>

#include <gtest/gtest.h>

namespace
{
class NoGLErrors : public ::testing::Environment
{
public:
    void TearDown() override
    {
        EXPECT_EQ(headless::HeadlessViewer::getProcessGLErrorCount(), 0u)
            << "GL errors were raised in this run's frames (see the harness's first-error notice)";
    }
};

::testing::Environment* const g_noGLErrors = ::testing::AddGlobalTestEnvironment(new NoGLErrors);
} // namespace
