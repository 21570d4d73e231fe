// The bench's subcommands; each reads its own options and returns the exit status.
#ifndef OSGCLOUDS_BENCH_COMMANDS_H
#define OSGCLOUDS_BENCH_COMMANDS_H

#include <osg/ArgumentParser>

namespace bench
{
int runSampling(osg::ArgumentParser& args);
int runPhase(osg::ArgumentParser& args);
int runAccuracy(osg::ArgumentParser& args);
int runSlab(osg::ArgumentParser& args);
int runPhysics(osg::ArgumentParser& args);
int runRender(osg::ArgumentParser& args);
int runInfo(osg::ArgumentParser& args);
} // namespace bench

#endif
