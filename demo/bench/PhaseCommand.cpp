// osgclouds_bench phase: the cost of one evaluation of each phase function (the paper's
// Figure 5) timed with Google Benchmark, each function's normalisation integral, and the cost
// of one sample from each sampler.
#include "BenchCommon.h"
#include "Commands.h"
#include "PhaseSpec.h"

#include <osgClouds/reference/Numerics>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <benchmark/benchmark.h>

#include <cmath>
#include <cstdio>
#include <functional>
#include <iostream>
#include <map>

namespace bench
{
namespace optics = osgClouds::optics;
namespace optics_gpu = osgClouds::optics_gpu;

namespace
{
constexpr int kInputs = 4096; // a power of two; inputs cycle so the compiler cannot fold them

class CollectingReporter : public benchmark::BenchmarkReporter
{
public:
    std::map<std::string, double> medianNs;

    bool ReportContext(const Context&) override { return true; }
    void ReportRuns(const std::vector<Run>& runs) override
    {
        for (const Run& r : runs)
            if (r.run_type == Run::RT_Aggregate && r.aggregate_name == "median")
                medianNs[r.run_name.function_name] = r.GetAdjustedRealTime();
    }
};

struct Entry
{
    std::string name;
    std::string group; // "phase" or "sampler"
    std::string precision;
    std::function<double(double)> density; // for the normalisation integral (phase entries)
};
} // namespace

int runPhase(osg::ArgumentParser& args)
{
    const double k = readNumber(args, "--k", 0.87, -1.0, 1.0);
    const double g = readNumber(args, "--g", 0.87, -1.0, 1.0);
    const double minTime = readNumber(args, "--min-time", 0.05);
    if (!(minTime > 0.0 && minTime <= 60.0))
        throw UsageError("--min-time is seconds per benchmark, in (0, 60]");
    bool json = args.read("--json");
    rejectLeftovers(args);

    std::vector<double> cosD(kInputs);
    std::vector<float> cosF(kInputs);
    std::vector<glm::dvec2> uD(kInputs);
    osgClouds::Pcg32 rng(7);
    for (int i = 0; i < kInputs; ++i)
    {
        cosD[i] = 2.0 * rng.nextDouble() - 1.0;
        cosF[i] = float(cosD[i]);
        uD[i] = glm::dvec2(rng.nextDouble(), rng.nextDouble());
    }
    const optics::PhaseMixture mix = osgClouds::rayleighSchlick<optics::PhaseMixture>(0.05, 0.95, k);
    const optics_gpu::PhaseMixture mixF = osgClouds::rayleighSchlick<optics_gpu::PhaseMixture>(0.05, 0.95, k);
    const float kF = float(k), gF = float(g);

    std::vector<Entry> entries;
    // Generic lambdas so each timed call is inlined (a std::function would time its own
    // indirection, ~1.5 ns here, not the formula).
    auto addPhase = [&](const std::string& name, auto evalD, auto evalF)
    {
        entries.push_back({name, "phase", "double", [evalD](double c) { return double(evalD(c)); }});
        entries.push_back({name, "phase", "float", [evalF](double c) { return double(evalF(float(c))); }});
        benchmark::RegisterBenchmark((name + "/double").c_str(),
                                     [&cosD, evalD](benchmark::State& st)
                                     {
                                         int i = 0;
                                         for (auto _ : st)
                                             benchmark::DoNotOptimize(evalD(cosD[i++ & (kInputs - 1)]));
                                     })
            ->Repetitions(5)
            ->ReportAggregatesOnly(true)
            ->MinTime(minTime);
        benchmark::RegisterBenchmark((name + "/float").c_str(),
                                     [&cosF, evalF](benchmark::State& st)
                                     {
                                         int i = 0;
                                         for (auto _ : st)
                                             benchmark::DoNotOptimize(evalF(cosF[i++ & (kInputs - 1)]));
                                     })
            ->Repetitions(5)
            ->ReportAggregatesOnly(true)
            ->MinTime(minTime);
    };
    addPhase(
        "isotropic", [](double) { return optics::phaseIsotropic(); },
        [](float) { return optics_gpu::phaseIsotropic(); });
    addPhase(
        "rayleigh", [](double c) { return optics::phaseRayleigh(c); },
        [](float c) { return optics_gpu::phaseRayleigh(c); });
    addPhase(
        "schlick", [k](double c) { return optics::phaseSchlick(k, c); },
        [kF](float c) { return optics_gpu::phaseSchlick(kF, c); });
    addPhase(
        "hg", [g](double c) { return optics::phaseHG(g, c); },
        [gF](float c) { return optics_gpu::phaseHG(gF, c); });
    addPhase(
        "mix", [mix](double c) { return optics::phaseMixture(mix, c); },
        [mixF](float c) { return optics_gpu::phaseMixture(mixF, c); });

    // One sample (direction, value, pdf) from each sampler, targeting the mixture.
    const std::vector<std::pair<std::string, std::pair<int, double>>> samplers = {
        {"uniform", {optics::CLOUDS_SAMPLER_UNIFORM_SPHERE, 0.0}},
        {"schlick", {optics::CLOUDS_SAMPLER_SCHLICK, k}},
        {"rayleigh", {optics::CLOUDS_SAMPLER_RAYLEIGH, 0.0}},
        {"hg", {optics::CLOUDS_SAMPLER_HG, g}},
        {"mixture", {optics::CLOUDS_SAMPLER_MIXTURE, 0.0}},
    };
    for (const auto& s : samplers)
    {
        entries.push_back({"sample_" + s.first, "sampler", "double", nullptr});
        int id = s.second.first;
        double param = s.second.second;
        benchmark::RegisterBenchmark(("sample_" + s.first + "/double").c_str(),
                                     [&uD, &mix, id, param](benchmark::State& st)
                                     {
                                         int i = 0;
                                         const glm::dvec3 axis(0.0, 0.0, 1.0);
                                         for (auto _ : st)
                                             benchmark::DoNotOptimize(optics::samplePhase(
                                                 id, param, mix, axis, uD[i++ & (kInputs - 1)]));
                                     })
            ->Repetitions(5)
            ->ReportAggregatesOnly(true)
            ->MinTime(minTime);
    }

    int bargc = 1;
    char name[] = "osgclouds_bench";
    char* bargv[] = {name, nullptr};
    benchmark::Initialize(&bargc, bargv);
    CollectingReporter reporter;
    benchmark::RunSpecifiedBenchmarks(&reporter);
    benchmark::ClearRegisteredBenchmarks();

    std::vector<Json> rows;
    if (!json)
        std::printf("%-18s %-7s %12s %14s %12s\n", "function", "real", "ns/call", "integral", "|1-integral|");
    for (const Entry& e : entries)
    {
        double ns = reporter.medianNs[e.name + "/" + e.precision];
        Json row;
        row.field("name", e.name).field("group", e.group).field("precision", e.precision).field("ns", ns);
        double integral = std::nan("");
        if (e.density)
        {
            integral = osgClouds::integrateOverSphere(e.density);
            row.field("integral", integral).field("integral_error", std::fabs(1.0 - integral));
        }
        rows.push_back(row);
        if (!json && e.density)
            std::printf("%-18s %-7s %12.2f %14.10f %12.2e\n", e.name.c_str(), e.precision.c_str(), ns,
                        integral, std::fabs(1.0 - integral));
        else if (!json)
            std::printf("%-18s %-7s %12.2f %14s %12s\n", e.name.c_str(), e.precision.c_str(), ns, "-", "-");
    }
    if (json)
    {
        Json j;
        j.field("command", "phase")
            .field("k", k)
            .field("g", g)
            .field("mix_beta", std::vector<double>{0.05, 0.95});
        j.field("timer", "Google Benchmark, median of 5 repetitions, real time per call");
        j.field("entries", rows);
        std::cout << j.str() << std::endl;
    }
    else
        std::printf("\nns: median of 5 Google Benchmark repetitions (real time); integral: over the sphere, "
                    "graded Gauss-Legendre.\nk = %g (schlick, mix), g = %g (hg), mix = 0.05 rayleigh + 0.95 "
                    "schlick\n",
                    k, g);
    return 0;
}

} // namespace bench
