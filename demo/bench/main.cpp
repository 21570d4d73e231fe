// osgclouds_bench: reproduces the paper's figures and shows what accuracy costs in time.
#include "BenchCommon.h"
#include "Commands.h"
#include "PhaseSpec.h"

#include <osgClouds/Version>

#include <osg/ApplicationUsage>
#include <osg/ArgumentParser>
#include <osg/Notify>

#include <cstdio>
#include <cstring>
#include <exception>
#include <iostream>

namespace
{
void describe(osg::ApplicationUsage& usage)
{
    usage.setApplicationName("osgclouds_bench");
    usage.setDescription("osgClouds bench: the paper's figures, and what accuracy costs in time.");
    usage.setCommandLineUsage("osgclouds_bench <sampling|phase|accuracy|slab|physics|render|info> [options]");
    usage.addCommandLineOption("sampling", "Figure 6: share of sampled scattering angles per bin");
    usage.addCommandLineOption("phase",
                               "Figure 5: time per phase-function evaluation, normalisation integrals");
    usage.addCommandLineOption("accuracy",
                               "the price list: relight time and error of every lighting setting");
    usage.addCommandLineOption(
        "slab", "Monte Carlo reference: R and T of a slab (--albedo, --tau, --mu0, --paths, "
                "--phase, --g, --seed, --threads, --max-bounces, --progress), published value");
    usage.addCommandLineOption(
        "physics",
        "each mode against the path tracer's multiple scattering, view by view: "
        "image error, brightness and p90 ratios, relight and render time "
        "(--views above,nadir,side,below,sun,slab (or flank), --modes "
        "default,paper,rtrc,cvvr, --sun-elevation, --sun-azimuth (every view's), "
        "--seed 2 (the field), --trace-seed 1, --albedo, --peak-extinction 0.05, "
        "--noise-target 0.05 with --max-paths 65536, or --paths N, --size 32x24, "
        "--supersample 2, --medium trilinear|piecewise, --camera-azimuth -60 "
        "(flank), --no-control, --photons N and --photon-downsample F (the scattered light's), --threads, "
        "--out DIR for physics_<view>.png)");
    usage.addCommandLineOption(
        "render",
        "frame time of each mode through OSG on OSMesa, image error against a "
        "512-step reference, the paper's Table 1 beside; a sun-change run "
        "(--size 640x480, --frames 10, --warmup 2, --modes naive,default,rtrc,"
        "cvvr,paper, --reference-steps 512, --nx/--ny/--nz, --elevation 30, "
        "--azimuth 40, --sun-changes 100, --sun-step 0.5, --flicker-steps 4 (0: none), --pt-paths 1024, "
        "--pt-size 48x30, --light-threads 0, --light-priority idle|background|normal, "
        "--light-budget MS|auto (auto: paced on a software GL), --light-downsample F, --photons N, "
        "--render-threads N (llvmpipe), "
        "--volume FILE (a WRF .nc or any .clouds source instead of the field, "
        "framed on its clouds), "
        "--step-cells, --skip-block (0: off), --early-exit, --max-steps, --ms-octaves, --ms-energy, "
        "--ms-extinction, --ms-anisotropy, "
        "--no-jitter, --no-tight-bounds, --scene-depth, --visibility KM, --detail on|off, --detail-scale M, "
        "--detail-strength S, --out DIR, --quiet)");
    usage.addCommandLineOption("info FILE",
                               "what a cloud source holds: a WRF file (.nc; --time N, --levels N) or "
                               "anything the .clouds plugin reads; grid, extent, extinction, column optical "
                               "depths, time steps, repairs, variables used and missing (--json)");
    usage.addCommandLineOption("--phase <name>", std::string("sampling: target phase function: ") +
                                                     bench::phaseNamesHelp() + " (default schlick)");
    usage.addCommandLineOption("--k <k>", "Schlick parameter in [-1, 1], k > 0 forward (default 0.87)");
    usage.addCommandLineOption("--g <g>",
                               "asymmetry in [-1, 1]; mapped to k = 1.55g - 0.55g^3 for schlick/mix");
    usage.addCommandLineOption("--beta-rayleigh <b> --beta-schlick <b>", "mix weights (default 0.05, 0.95)");
    usage.addCommandLineOption("--sampler <name>", "sampling: uniform, importance (default) or mixture");
    usage.addCommandLineOption("--samples <n>", "sampling: number of samples (default 100)");
    usage.addCommandLineOption("--seed <n>", "sampling: random seed (default 1)");
    usage.addCommandLineOption("--bins <e0,e1,...>",
                               "sampling: bin edges in degrees (default 0,40,50,100,180)");
    usage.addCommandLineOption("--plot <file.png>", "sampling: draw the sampled density with gnuplot");
    usage.addCommandLineOption("--min-time <s>",
                               "phase: minimum seconds per benchmark repetition (default 0.05)");
    usage.addCommandLineOption("--nx <n> --ny <n> --nz <n>",
                               "accuracy: procedural field size (default 400 400 50)");
    usage.addCommandLineOption("--elevation <deg> --azimuth <deg>", "accuracy: the sun (default 30, 40)");
    usage.addCommandLineOption("--directions <n,...>", "accuracy: N to sweep (default 1,2,4,...,256)");
    usage.addCommandLineOption("--downsample <f,...>",
                               "accuracy: light resolutions to sweep (default 1,2,4)");
    usage.addCommandLineOption(
        "--photons <n,...>",
        "accuracy: photon counts of the scattered light to price (default 16384,65536,262144; 0 none)");
    usage.addCommandLineOption("--samplers <s,...>", "accuracy: uniform, importance, mixture (default all)");
    usage.addCommandLineOption("--repeats <n>",
                               "accuracy: relights per setting, the median is reported (default 3)");
    usage.addCommandLineOption("--seeds <n>",
                               "accuracy: direction patterns per cone setting, RMS error (default 1)");
    usage.addCommandLineOption("--reference-directions <n>",
                               "accuracy: N of the converged model (default 4096)");
    usage.addCommandLineOption("--image-paths <n>",
                               "accuracy: path-traced paths per pixel of the small-cloud image "
                               "error of every setting (default 512; 0: no image error)");
    usage.addCommandLineOption("--image-size <WxH>", "accuracy: pixels of that image (default 48x30)");
    usage.addCommandLineOption("--quiet", "accuracy: no progress on stderr");
    usage.addCommandLineOption("--csv <file> --plot <file.png>",
                               "accuracy: write the table and the error-time plot");
    usage.addCommandLineOption("--json", "print one JSON object instead of a table");
    usage.addCommandLineOption("-h or --help", "this text");
}
} // namespace

namespace
{
// Every OSG message to stderr: stdout carries the tables and the JSON alone.
class StderrNotifyHandler : public osg::NotifyHandler
{
public:
    void notify(osg::NotifySeverity, const char* message) override { std::fputs(message, stderr); }
};
} // namespace

int main(int argc, char** argv)
{
    osg::setNotifyHandler(new StderrNotifyHandler);
    osg::ArgumentParser args(&argc, argv);
    describe(*args.getApplicationUsage());
    if (argc < 2 || args.read("-h") || args.read("--help"))
    {
        args.getApplicationUsage()->write(std::cout, osg::ApplicationUsage::COMMAND_LINE_OPTION);
        std::cout << "osgClouds " << osgCloudsGetVersion() << std::endl;
        return argc < 2 ? 2 : 0;
    }
    std::string command = args[1];
    args.remove(1);
    try
    {
        if (command == "sampling")
            return bench::runSampling(args);
        if (command == "phase")
            return bench::runPhase(args);
        if (command == "accuracy")
            return bench::runAccuracy(args);
        if (command == "slab")
            return bench::runSlab(args);
        if (command == "physics")
            return bench::runPhysics(args);
        if (command == "info")
            return bench::runInfo(args);
#ifdef OSGCLOUDS_BENCH_RENDER
        if (command == "render")
            return bench::runRender(args);
#endif
        throw bench::UsageError("unknown subcommand '" + command +
                                "' (known: sampling, phase, accuracy, slab, physics, render, info)");
    }
    catch (const bench::UsageError& e)
    {
        std::cerr << "osgclouds_bench: " << e.what() << std::endl;
        return 2;
    }
    catch (const std::exception& e)
    {
        std::cerr << "osgclouds_bench " << command << ": " << e.what() << std::endl;
        return 1;
    }
}
