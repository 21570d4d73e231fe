// osgclouds_bench sampling: the paper's Figure 6, the density of sampled scattering angles.
#include "BenchCommon.h"
#include "Commands.h"
#include "PhaseSpec.h"

#include <osgClouds/reference/Numerics>
#include <osgClouds/Optics>
#include <osgClouds/Random>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>

#include <unistd.h>

namespace bench
{
namespace optics = osgClouds::optics;

namespace
{
const double kDeg = M_PI / 180.0;

// The share of the angles in each bin [e_i, e_i+1] under a CDF in cos_theta.
template <class Cdf> std::vector<double> binShares(const std::vector<double>& edgesDeg, Cdf cdf)
{
    std::vector<double> out;
    for (std::size_t i = 0; i + 1 < edgesDeg.size(); ++i)
        out.push_back(cdf(std::cos(edgesDeg[i] * kDeg)) - cdf(std::cos(edgesDeg[i + 1] * kDeg)));
    return out;
}

std::vector<double> schlickShares(const std::vector<double>& edges, double k)
{
    return binShares(edges, [k](double c) { return optics::cdfSchlick(k, c); });
}

std::string percentList(const std::vector<double>& v)
{
    std::ostringstream s;
    s.setf(std::ios::fixed);
    s.precision(1);
    for (std::size_t i = 0; i < v.size(); ++i)
        s << (i ? "/" : "") << 100.0 * v[i];
    return s.str();
}

void writePlot(const std::string& file, const PhaseSpec& phase, const SamplerSpec& sampler,
               const std::vector<double>& angles, std::size_t samples)
{
    if (file.find('\'') != std::string::npos)
        throw UsageError("--plot: the file name must not contain a single quote");
    namespace fs = std::filesystem;
    fs::path dir = fs::temp_directory_path() / ("osgclouds_plot_" + std::to_string(::getpid()));
    fs::create_directories(dir);
    // Per-degree density of the sampled angles, and the exact densities of sampler and target.
    std::vector<double> hist(180, 0.0);
    for (double a : angles)
        hist[std::min(179, int(a))] += 1.0;
    {
        std::ofstream out(dir / "density.dat");
        for (int d = 0; d < 180; ++d)
        {
            double c0 = std::cos(d * kDeg), c1 = std::cos((d + 1) * kDeg);
            double exact = optics::samplerCdf(sampler.sampler, sampler.param, phase.target, c0) -
                           optics::samplerCdf(sampler.sampler, sampler.param, phase.target, c1);
            double target = optics::cdfMixture(phase.target, c0) - optics::cdfMixture(phase.target, c1);
            out << d + 0.5 << " " << hist[d] / double(samples) << " " << exact << " " << target << "\n";
        }
    }
    {
        std::ofstream gp(dir / "plot.gp");
        gp << "set terminal pngcairo size 900,540 noenhanced\n"
           << "set output '" << file << "'\n"
           << "set title \"Sampled scattering angles, " << samples << " samples\\n"
           << phase.text << "\\n"
           << sampler.text << "\"\n"
           << "set xlabel 'scattering angle (degrees)'\nset ylabel 'share per degree'\n"
           << "set logscale y\nset xrange [0:180]\nset key top right\nset style fill solid 0.35\nset "
              "boxwidth 1 absolute\n"
           << "plot '" << (dir / "density.dat").string()
           << "' using 1:($2>0?$2:1/0) with boxes title 'sampled', "
           << "'' using 1:3 with lines lw 2 title 'sampler, exact', "
           << "'' using 1:4 with lines lw 2 dt 2 title 'target phase function'\n";
    }
    std::string cmd = "gnuplot '" + (dir / "plot.gp").string() + "'";
    int status = std::system(cmd.c_str());
    fs::remove_all(dir);
    if (status != 0)
        throw std::runtime_error("gnuplot failed (is gnuplot installed?) running " + cmd);
}
} // namespace

int runSampling(osg::ArgumentParser& args)
{
    PhaseSpec phase = readPhaseSpec(args, "schlick");
    SamplerSpec sampler = readSamplerSpec(args, phase);
    const long long samples = readInteger(args, "--samples", 100, 1, 1000000000ll);
    const long long seed = readInteger(args, "--seed", 1, 0, 0x7fffffffffffffffll);
    std::string text;
    std::vector<double> edges = {0, 40, 50, 100, 180};
    if (readValue(args, "--bins", text))
        edges = parseNumberList("--bins", text);
    if (edges.size() < 2)
        throw UsageError("--bins needs at least two edges, e.g. 0,40,50,100,180");
    for (std::size_t i = 0; i < edges.size(); ++i)
    {
        if (edges[i] < 0.0 || edges[i] > 180.0)
            throw UsageError("--bins: edge " + Json::number(edges[i]) + " is outside [0, 180] degrees");
        if (i > 0 && !(edges[i] > edges[i - 1]))
            throw UsageError("--bins: edges must increase strictly, " + Json::number(edges[i - 1]) +
                             " then " + Json::number(edges[i]));
    }
    std::string plotFile;
    bool plot = readValue(args, "--plot", plotFile);
    bool json = args.read("--json");
    rejectLeftovers(args);
    if (plot)
        requireWritable("--plot", plotFile);

    // Draw the samples: angles in degrees, and the estimator weights value/pdf whose mean
    // estimates the integral of the target phase function (1).
    osgClouds::Pcg32 rng(std::uint64_t(seed), 0x5eed);
    std::vector<long long> counts(edges.size() - 1, 0);
    std::vector<double> angles;
    angles.reserve(std::size_t(samples));
    long long outside = 0;
    double wSum = 0.0, wSum2 = 0.0;
    const glm::dvec3 axis(0.0, 0.0, 1.0);
    for (long long n = 0; n < samples; ++n)
    {
        glm::dvec2 u(rng.nextDouble(), rng.nextDouble());
        optics::PhaseSample s = optics::samplePhase(sampler.sampler, sampler.param, phase.target, axis, u);
        double w = optics::sampleWeight(s);
        wSum += w;
        wSum2 += w * w;
        double angle = std::acos(std::clamp(s.cos_theta, -1.0, 1.0)) / kDeg;
        angles.push_back(angle);
        std::size_t bin = 0;
        while (bin + 1 < edges.size() && angle >= edges[bin + 1])
            ++bin;
        if (angle < edges.front() || angle > edges.back())
            ++outside;
        else
            ++counts[std::min(bin, counts.size() - 1)];
    }
    std::vector<double> fraction;
    for (long long c : counts)
        fraction.push_back(double(c) / double(samples));
    std::vector<double> expected = binShares(
        edges, [&](double c) { return optics::samplerCdf(sampler.sampler, sampler.param, phase.target, c); });
    std::vector<double> target =
        binShares(edges, [&](double c) { return optics::cdfMixture(phase.target, c); });

    std::vector<std::size_t> chiCounts(counts.begin(), counts.end());
    std::vector<double> chiExpected = expected;
    double inside = 0.0;
    for (double e : expected)
        inside += e;
    if (edges.front() > 0.0 || edges.back() < 180.0)
    {
        chiCounts.push_back(std::size_t(outside));
        chiExpected.push_back(std::max(0.0, 1.0 - inside));
    }
    osgClouds::ChiSquareResult chi = osgClouds::chiSquareTest(chiCounts, chiExpected);

    double wMean = wSum / double(samples);
    double wVar = samples > 1 ? std::max(0.0, (wSum2 - wSum * wMean) / double(samples - 1)) : 0.0;

    // The paper's Figure 6 against the exact eq. 6 on its own bins.
    const std::vector<double> paperEdges = {0, 40, 50, 100, 180};
    const std::vector<double> paperShares = {0.70, 0.20, 0.08, 0.02};
    std::vector<double> eq6k087 = schlickShares(paperEdges, 0.87);
    double kOfG087 = optics::schlickKFromG(0.87);
    std::vector<double> eq6g087 = schlickShares(paperEdges, kOfG087);
    std::ostringstream note;
    note << "fraction is what the " << samples
         << " samples gave; expected_fraction is the exact distribution of the "
         << "sampler (eq. 6 itself for the Schlick sampler). The paper's Figure 6 counts 70/20/8/2 "
            "(0-40/40-50/"
         << "50-100/100-180 deg, g = 0.87) are illustrative: eq. 6 gives " << percentList(eq6k087)
         << " % at k = 0.87 and " << percentList(eq6g087) << " % at k = " << kOfG087 << " (g = 0.87 mapped).";

    if (json)
    {
        Json j;
        j.field("command", "sampling").field("phase", phase.phase).field("phase_detail", phase.text);
        std::isnan(phase.k) ? j.null("k") : j.field("k", phase.k);
        std::isnan(phase.g) ? j.null("g") : j.field("g", phase.g);
        if (phase.phase == "mix")
            j.field("beta_rayleigh", phase.betaRayleigh).field("beta_schlick", phase.betaSchlick);
        j.field("sampler", sampler.name).field("sampler_detail", sampler.text);
        j.field("samples", samples).field("seed", seed);
        j.field("bins_deg", edges).field("counts", counts).field("fraction", fraction);
        j.field("outside_fraction", double(outside) / double(samples));
        j.field("expected_fraction", expected).field("target_fraction", target);
        j.field("chi2", chi.chi2).field("chi2_dof", chi.dof).field("chi2_p", chi.pValue);
        j.field("weight_mean", wMean).field("weight_variance", wVar);
        Json paper;
        paper.field("bins_deg", paperEdges)
            .field("paper_fraction", paperShares)
            .field("eq6_fraction_k_0.87", eq6k087)
            .field("k_of_g_0.87", kOfG087)
            .field("eq6_fraction_g_0.87", eq6g087);
        j.field("paper_fig6", paper).field("note", note.str());
        std::cout << j.str() << std::endl;
    }
    else
    {
        std::printf("Sampled scattering angles (paper, Figure 6)\n");
        std::printf("  phase    %s\n  sampler  %s\n  samples  %lld (seed %lld)\n\n", phase.text.c_str(),
                    sampler.text.c_str(), samples, seed);
        std::printf("  %-16s %10s %10s %10s %10s\n", "bin (deg)", "count", "sampled", "expected", "target");
        for (std::size_t i = 0; i < counts.size(); ++i)
        {
            char bin[32];
            std::snprintf(bin, sizeof(bin), "%g-%g", edges[i], edges[i + 1]);
            std::printf("  %-16s %10lld %9.2f%% %9.2f%% %9.2f%%\n", bin, counts[i], 100.0 * fraction[i],
                        100.0 * expected[i], 100.0 * target[i]);
        }
        if (outside)
            std::printf("  %-16s %10lld\n", "outside bins", outside);
        std::printf("\n  chi-square %.3g on %d dof, p = %.3g\n", chi.chi2, chi.dof, chi.pValue);
        std::printf("  weight value/pdf: mean %.6g (estimates 1), variance %.6g\n\n", wMean, wVar);
        std::printf("  %s\n", note.str().c_str());
    }
    if (plot)
        writePlot(plotFile, phase, sampler, angles, std::size_t(samples));
    return 0;
}

} // namespace bench
