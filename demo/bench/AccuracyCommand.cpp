// osgclouds_bench accuracy: the price list of the lighting pre-pass. For every mode, sampler,
// number of directions and light resolution: the relight time (median of repeated runs) and
// the error against the converged model, so a user can pick a setting knowing its cost.
//
// The light-volume error says how far a setting is from its own converged model, not from the
// physics; so each setting is also relit on the small cloud of `physics` (PhysicsScene.h) and
// its image compared with the path tracer's: the image error a user would see. That cloud is its
// own fixed scene (32 x 32 x 16 cells, its own sun and camera): the field options, --seed and the
// sun options here do not change it; the setting's mode, sampler, N, downsample and pattern seed
// do.
//
// The scattered light (LightModel::photons, the default preset's) is priced in rows of mode
// "photons": direct light by Beer-Lambert plus N photons (N in the directions column, --photons),
// the photon grid at its automatic factor. Its error is the photons' own noise: the relative RMS
// difference of the fluence between two photon patterns (photonSeed 1 and 2), over sqrt 2; its
// image error is the view pass with the scattered light against the path tracer.
#include "BenchCommon.h"
#include "Commands.h"
#include "PhysicsScene.h"

#include <osgClouds/GridSampling>
#include <osgClouds/LightVolume>
#include <osgClouds/Optics>
#include <osgClouds/ProceduralCumulus>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <map>
#include <memory>
#include <sstream>

#include <unistd.h>

namespace bench
{
namespace optics = osgClouds::optics;
using osgClouds::LightModel;

namespace
{
struct Run
{
    std::string mode, sampler;
    int directions = 0, downsample = 1;
    double relightMs = 0.0, error = 0.0, errorVsCone = 0.0;
    /** On the small cloud against the path tracer (PhysicsScene); NaN when that is off. */
    ImageError image;
};

const char* samplerLabel(int sampler)
{
    return sampler == optics::CLOUDS_SAMPLER_UNIFORM_CONE ? "uniform"
           : sampler == optics::CLOUDS_SAMPLER_SCHLICK    ? "importance"
                                                          : "mixture";
}

// The light at every fine cell centre: the light volume itself at full resolution, else its
// trilinear interpolation (what the renderer does with a coarse light volume).
std::vector<float> atFineCentres(const osgClouds::LightVolume& light, const osgClouds::VolumeGrid& fine)
{
    if (light.getGrid().nx == fine.nx && light.getGrid().ny == fine.ny && light.getGrid().nz == fine.nz)
        return light.getRadiance();
    osgClouds::GridSampler sampler(light.getGrid());
    std::vector<float> out(fine.voxelCount());
    for (int k = 0; k < fine.nz; ++k)
    {
        double z = fine.origin.z() + 0.5 * (fine.zLevels[k] + fine.zLevels[k + 1]);
        for (int j = 0; j < fine.ny; ++j)
            for (int i = 0; i < fine.nx; ++i)
            {
                osg::Vec3d p(fine.origin.x() + (i + 0.5) * fine.dx, fine.origin.y() + (j + 0.5) * fine.dy, z);
                out[fine.index(i, j, k)] = sampler.sample(light.getRadiance().data(), p);
            }
    }
    return out;
}

// Relative RMSE over the cloudy cells: sqrt(mean((a - ref)^2)) / mean(ref).
double relativeRmse(const std::vector<float>& a, const std::vector<float>& ref,
                    const std::vector<float>& sigma)
{
    double se = 0.0, sum = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < ref.size(); ++i)
        if (sigma[i] > 0.0f)
        {
            double d = double(a[i]) - double(ref[i]);
            se += d * d;
            sum += ref[i];
            ++n;
        }
    return (n == 0 || sum <= 0.0) ? 0.0 : std::sqrt(se / n) / (sum / n);
}

double median(std::vector<double> v)
{
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : (v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]));
}

void writePlot(const std::string& file, const std::string& csv, const std::string& title)
{
    if (file.find('\'') != std::string::npos || csv.find('\'') != std::string::npos)
        throw UsageError("--plot: file names must not contain a single quote");
    namespace fs = std::filesystem;
    fs::path script =
        fs::temp_directory_path() / ("osgclouds_accuracy_" + std::to_string(::getpid()) + ".gp");
    {
        std::ofstream gp(script);
        gp << "set terminal pngcairo size 960,640 noenhanced\nset output '" << file << "'\n"
           << "set title \"" << title << "\"\nset datafile separator ','\n"
           << "set logscale xy\nset xlabel 'relight time (ms, median)'\nset ylabel 'relative RMSE against "
              "the converged model'\n"
           << "set key top right box opaque font ',9'\nset grid\n"
           << "plot ";
        const char* series[][3] = {{"cone", "uniform", "cone, uniform in the cone"},
                                   {"cone", "importance", "cone, Schlick importance (paper)"},
                                   {"cone", "mixture", "cone, exact mixture"}};
        for (int s = 0; s < 3; ++s)
            gp << (s ? ", " : "") << "'" << csv << "' using ((strcol(1) eq '" << series[s][0]
               << "' && strcol(2) eq '" << series[s][1]
               << "' && $4 == 1) ? $5 : 1/0):6 with linespoints title '" << series[s][2] << "'";
        gp << ", '" << csv
           << "' using ((strcol(1) eq 'cone' && strcol(2) eq 'importance' && $4 > 1) ? $5 : 1/0):6"
           << " with points pt 7 ps 1.5 title 'cone, importance, light 2x and 4x coarser'";
        gp << ", '" << csv << "' using ((strcol(1) ne 'cone') ? $5 : 1/0):7 with points pt 5 ps 1.5"
           << " title 'single, forward (against converged cone)'\n";
    }
    std::string cmd = "gnuplot '" + script.string() + "'";
    int status = std::system(cmd.c_str());
    std::filesystem::remove(script);
    if (status != 0)
        throw std::runtime_error("gnuplot failed (is gnuplot installed?) running " + cmd);
}
} // namespace

int runAccuracy(osg::ArgumentParser& args)
{
    std::string text;
    osgClouds::ProceduralCumulusParams field;
    field.nx = int(readInteger(args, "--nx", field.nx, 1, 4096));
    field.ny = int(readInteger(args, "--ny", field.ny, 1, 4096));
    field.nz = int(readInteger(args, "--nz", field.nz, 1, 4096));
    // Keep the paper's 1 km cells when the grid is resized.
    field.sizeX = field.nx * 1000.0;
    field.sizeY = field.ny * 1000.0;
    field.seed = std::uint32_t(readInteger(args, "--seed", field.seed, 0, 0xffffffffll));
    const double elevation = readNumber(args, "--elevation", 30.0);
    const double azimuth = readNumber(args, "--azimuth", 40.0);
    if (elevation < -90.0 || elevation > 90.0) // its own message
        throw UsageError("--elevation is degrees in [-90, 90]");
    const int repeats = int(readInteger(args, "--repeats", 3, 1, 1000));
    const int seeds = int(readInteger(args, "--seeds", 1, 1, 64));
    const int referenceN = int(readInteger(args, "--reference-directions", 4096, 1, 65536));
    const std::vector<int> directions =
        readIntegerList(args, "--directions", {1, 2, 4, 8, 16, 32, 64, 128, 256}, 1, 65536);
    const std::vector<int> downsamples = readIntegerList(args, "--downsample", {1, 2, 4}, 1, 64);
    const std::vector<int> photonCounts =
        readIntegerList(args, "--photons", {1 << 14, 1 << 16, 1 << 18}, 0, 1 << 26);
    std::vector<int> samplers = {optics::CLOUDS_SAMPLER_UNIFORM_CONE, optics::CLOUDS_SAMPLER_SCHLICK,
                                 optics::CLOUDS_SAMPLER_MIXTURE};
    if (readValue(args, "--samplers", text))
    {
        samplers.clear();
        for (const std::string& s : splitList(text))
        {
            if (s == "uniform")
                samplers.push_back(optics::CLOUDS_SAMPLER_UNIFORM_CONE);
            else if (s == "importance")
                samplers.push_back(optics::CLOUDS_SAMPLER_SCHLICK);
            else if (s == "mixture")
                samplers.push_back(optics::CLOUDS_SAMPLER_MIXTURE);
            else
                throw UsageError("--samplers: unknown sampler '" + s +
                                 "' (known: uniform, importance, mixture)");
        }
    }
    // The small cloud's reference: 512 paths per pixel on 48 x 30 pixels (404 cloud pixels)
    // trace in about a second on two cores, and with a relight and a render per setting the
    // image error adds about 4 s to the default sweep of 51 settings. The tracer's noise is then
    // about 34 % in rel. RMSE; image_error_minus_noise removes it in quadrature, and as every
    // setting is compared with the same traced image, the noise shifts them nearly alike.
    const long long imagePaths = readInteger(args, "--image-paths", 512, 0, 10000000ll);
    int imageWidth = 48, imageHeight = 30;
    if (readValue(args, "--image-size", text))
        parseSize("--image-size", text, imageWidth, imageHeight);
    std::string csvFile, plotFile;
    bool csv = readValue(args, "--csv", csvFile);
    bool plot = readValue(args, "--plot", plotFile);
    if (plot && !csv)
        csvFile = plotFile + ".csv", csv = true;
    bool json = args.read("--json");
    bool quiet = args.read("--quiet");
    rejectLeftovers(args);
    // Before the sweep, which takes minutes.
    if (plot)
        requireWritable("--plot", plotFile);
    if (csv)
        requireWritable(plot && csvFile == plotFile + ".csv" ? "--plot" : "--csv", csvFile);

    std::string error;
    osg::ref_ptr<osgClouds::CloudVolume> volume = osgClouds::makeProceduralCumulus(field, &error);
    if (!volume)
        throw UsageError(error);
    const osgClouds::VolumeGrid& grid = volume->getGrid();
    const osg::Vec3d sun = sunDirection(elevation, azimuth);
    auto log = [&](const std::string& line)
    {
        if (!quiet)
            std::cerr << line << std::endl;
    };

    // The small cloud and its path-traced reference, once for every run. The single-scattering
    // control is physics' business, not the price list's: not traced.
    std::unique_ptr<PhysicsScene> scene;
    double imageMs = 0.0; // all the time the image error takes: the tracer, relights, renders
    auto msSince = [](std::chrono::steady_clock::time_point start)
    { return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count(); };
    if (imagePaths > 0)
    {
        const auto start = std::chrono::steady_clock::now();
        PhysicsSceneSettings s;
        s.width = imageWidth;
        s.height = imageHeight;
        s.paths = std::uint64_t(imagePaths);
        s.singleScatterControl = false;
        if (!quiet)
            s.progress = stageProgressPrinter("accuracy: small cloud, ");
        scene = std::make_unique<PhysicsScene>(makePhysicsScene(s));
        imageMs += msSince(start);
    }

    // Relights a model `repeats` times; returns the last light volume and the median time.
    auto relight = [&](const LightModel& m, double& ms)
    {
        std::vector<double> times;
        osg::ref_ptr<osgClouds::LightVolume> light;
        for (int r = 0; r < repeats; ++r)
        {
            osgClouds::LightResult res = osgClouds::computeLight(*volume, sun, m);
            if (!res.light)
                throw std::runtime_error(res.error);
            times.push_back(res.light->getComputeMs());
            light = res.light;
        }
        ms = median(times);
        return light;
    };

    // The converged models: each mode at full resolution, the cone mode with referenceN
    // stratified directions of the exact mixture sampler.
    std::map<std::string, std::vector<float>> reference;
    std::map<std::string, double> referenceMs;
    for (LightModel::Mode mode : {LightModel::SINGLE, LightModel::FORWARD, LightModel::CONE})
    {
        LightModel m = LightModel::converged(mode, referenceN);
        log(std::string("accuracy: converged ") + LightModel::modeName(mode) + " model...");
        osgClouds::LightResult res = osgClouds::computeLight(*volume, sun, m);
        if (!res.light)
            throw std::runtime_error(res.error);
        reference[LightModel::modeName(mode)] = res.light->getRadiance();
        referenceMs[LightModel::modeName(mode)] = res.light->getComputeMs();
    }
    const std::vector<float>& sigma = volume->getExtinction();
    const std::vector<float>& coneRef = reference["cone"];

    std::vector<Run> runs;
    auto measure = [&](const LightModel& m, const std::string& samplerName)
    {
        Run run;
        const bool photons = m.photons > 0;
        run.mode = photons ? "photons" : LightModel::modeName(m.mode);
        run.sampler = samplerName;
        run.directions = photons ? m.photons : m.mode == LightModel::CONE ? m.directions : 0;
        run.downsample = m.downsample;
        // The cone estimate depends on the shift of its direction pattern: with several seeds
        // the error is the root mean square over them (the time is the median over all). The
        // photons' error is the difference of two patterns.
        const int patterns = m.mode == LightModel::CONE ? seeds : photons ? std::max(2, seeds) : 1;
        std::vector<float> firstFluence;
        double photonNoise = 0.0;
        std::vector<double> times;
        double se = 0.0, seCone = 0.0, seImage = 0.0, ratioImage = 0.0;
        for (int p = 0; p < patterns; ++p)
        {
            LightModel mp = m;
            mp.seed = m.seed + std::uint32_t(p);
            mp.photonSeed = m.photonSeed + std::uint32_t(p);
            double ms = 0.0;
            osg::ref_ptr<osgClouds::LightVolume> light = relight(mp, ms);
            times.push_back(ms);
            if (photons)
            {
                const std::vector<float>& mom = light->getScattered().moments;
                std::vector<float> fluence(light->getScattered().grid.voxelCount());
                for (std::size_t c = 0; c < fluence.size(); ++c)
                    fluence[c] = mom[4 * c];
                if (p == 0)
                    firstFluence = fluence;
                else
                {
                    double d = 0.0, s = 0.0;
                    for (std::size_t c = 0; c < fluence.size(); ++c)
                    {
                        d += (double(fluence[c]) - firstFluence[c]) * (double(fluence[c]) - firstFluence[c]);
                        s += double(firstFluence[c]) * firstFluence[c];
                    }
                    const double e = s > 0.0 ? std::sqrt(d / s / 2.0) : 0.0;
                    photonNoise += e * e;
                }
            }
            std::vector<float> fine = atFineCentres(*light, grid);
            double e1 = relativeRmse(fine, reference[run.mode], sigma),
                   e2 = relativeRmse(fine, coneRef, sigma);
            se += e1 * e1;
            seCone += e2 * e2;
            if (scene)
            {
                const auto start = std::chrono::steady_clock::now();
                const ImageError ie = scene->evaluate(mp).vsFull;
                imageMs += msSince(start);
                seImage += ie.relRmse * ie.relRmse;
                ratioImage += ie.meanRatio;
            }
        }
        run.relightMs = median(times);
        run.error = photons ? std::sqrt(photonNoise / (patterns - 1)) : std::sqrt(se / patterns);
        run.errorVsCone = std::sqrt(seCone / patterns);
        if (scene)
        {
            // Over several patterns, like the light-volume error: the RMS of the image errors
            // (the noise is then removed from the RMS) and the mean of the ratios.
            run.image.relRmse = std::sqrt(seImage / patterns);
            run.image.relRmseMinusNoise = scene->full.withoutNoise(run.image.relRmse);
            run.image.meanRatio = ratioImage / patterns;
        }
        runs.push_back(run);
        std::ostringstream line;
        line << "accuracy: " << run.mode << " " << run.sampler << " N=" << run.directions
             << " down=" << run.downsample << "  " << run.relightMs << " ms  error " << run.error;
        if (scene)
            line << "  image error " << run.image.relRmse;
        log(line.str());
    };
    for (int f : downsamples)
    {
        LightModel m;
        m.downsample = f;
        m.mode = LightModel::SINGLE;
        measure(m, "-");
        m.mode = LightModel::FORWARD;
        measure(m, "-");
        m.mode = LightModel::CONE;
        for (int s : samplers)
            for (int n : directions)
            {
                if (f > 1 && s != optics::CLOUDS_SAMPLER_SCHLICK)
                    continue; // resolution is swept with the paper's sampler only
                m.sampler = s;
                m.directions = n;
                measure(m, samplerLabel(s));
            }
    }

    for (int n : photonCounts)
    {
        if (n <= 0)
            continue;
        LightModel m;
        m.mode = LightModel::SINGLE;
        m.photons = n;
        measure(m, "-");
    }

    // A dense copy of the field (sigma_t dz = 1e4 in its densest cell): light underflows to zero
    // past the cloud surfaces, which must cost no more than the normal field (no denormals).
    double denseRatio = 0.0;
    {
        osgClouds::CloudVolume::Fields f;
        f.grid = grid;
        const float scale = float(1e4 / (volume->getMaxExtinction() * grid.dz(0)));
        f.extinction = volume->getExtinction();
        for (float& x : f.extinction)
            x *= scale;
        f.albedo = volume->getAlbedo();
        f.lobes = volume->getLobes();
        f.phaseWeights = volume->getPhaseWeights();
        osgClouds::CloudVolume::Report report;
        osg::ref_ptr<osgClouds::CloudVolume> dense =
            osgClouds::CloudVolume::create(f, osgClouds::CloudVolume::REJECT, report);
        if (!dense)
            throw std::runtime_error(report.error);
        LightModel m; // the default model
        std::vector<double> normalMs, denseMs;
        for (int r = 0; r < repeats; ++r)
        {
            normalMs.push_back(osgClouds::computeLight(*volume, sun, m).light->getComputeMs());
            denseMs.push_back(osgClouds::computeLight(*dense, sun, m).light->getComputeMs());
        }
        denseRatio = median(denseMs) / median(normalMs);
        log("accuracy: dense field relights in " + std::to_string(denseRatio) + "x the normal field's time");
    }

    // The figures the issue asks for, from this run.
    double singleMs = 0.0;
    for (const Run& r : runs)
        if (r.mode == "single" && r.downsample == 1)
            singleMs = r.relightMs;
    // Time for the importance sampler to reach each uniform run's error: the ratio of the
    // uniform run's time to the cheapest importance run (full resolution) at least as accurate.
    double bestSpeedup = 0.0;
    std::string speedupAt;
    for (const Run& u : runs)
    {
        if (u.mode != "cone" || u.sampler != "uniform" || u.downsample != 1)
            continue;
        double cheapest = -1.0;
        for (const Run& i : runs)
            if (i.mode == "cone" && i.sampler == "importance" && i.downsample == 1 && i.error <= u.error &&
                (cheapest < 0.0 || i.relightMs < cheapest))
                cheapest = i.relightMs;
        if (cheapest > 0.0 && u.relightMs / cheapest > bestSpeedup)
        {
            bestSpeedup = u.relightMs / cheapest;
            speedupAt = "uniform N=" + std::to_string(u.directions);
        }
    }
    // Exact mixture against importance at equal N.
    int mixtureNoWorse = 0, compared = 0;
    double logRatio = 0.0;
    for (const Run& m : runs)
        for (const Run& i : runs)
            if (m.mode == "cone" && i.mode == "cone" && m.sampler == "mixture" && i.sampler == "importance" &&
                m.downsample == 1 && i.downsample == 1 && m.directions == i.directions && i.error > 0.0)
            {
                ++compared;
                mixtureNoWorse += m.error <= i.error * 1.0001;
                logRatio += std::log(m.error / i.error);
            }
    const double mixtureRatio = compared ? std::exp(logRatio / compared) : 0.0;
    // The cheapest cone setting within 1 % of the converged model, against single.
    const Run* cheapestOk = nullptr;
    for (const Run& r : runs)
        if (r.mode == "cone" && r.error <= 0.01 && (!cheapestOk || r.relightMs < cheapestOk->relightMs))
            cheapestOk = &r;

    if (csv)
    {
        std::ofstream out(csvFile);
        // The image columns come last: writePlot reads the others by number. They are empty when
        // the image error is off, so the header does not depend on the options.
        out << "mode,sampler,directions,downsample,relight_ms,error,error_vs_cone,"
               "image_error,image_error_minus_noise,image_mean_ratio\n";
        for (const Run& r : runs)
        {
            out << r.mode << "," << r.sampler << "," << r.directions << "," << r.downsample << ","
                << r.relightMs << "," << r.error << "," << r.errorVsCone << ",";
            if (scene)
                out << r.image.relRmse << "," << r.image.relRmseMinusNoise << "," << r.image.meanRatio;
            else
                out << ",,";
            out << "\n";
        }
        if (!out)
            throw std::runtime_error("cannot write " + csvFile);
    }
    if (plot)
    {
        std::ostringstream title;
        title << "What accuracy costs: " << grid.nx << "x" << grid.ny << "x" << grid.nz
              << " procedural field, sun at " << elevation << " deg";
        writePlot(plotFile, csvFile, title.str());
    }

    if (json)
    {
        Json j;
        j.field("command", "accuracy").field("nx", grid.nx).field("ny", grid.ny).field("nz", grid.nz);
        j.field("elevation_deg", elevation)
            .field("azimuth_deg", azimuth)
            .field("repeats", repeats)
            .field("seeds", seeds);
        j.field("reference_directions", referenceN).field("reference_cone_ms", referenceMs["cone"]);
        j.field("error_definition",
                "relative RMSE over cloudy cells against the converged model of the same mode "
                "at full resolution (cone: exact mixture, reference_directions stratified); "
                "for the cone, the RMS over the seeds' direction patterns");
        j.field("image_error_definition",
                "image_error = sqrt(mean((mode - pt)^2)) / mean(pt) of the setting's view-pass image of "
                "physics' small cloud against its path tracer (image_reference) over the cloud pixels, the "
                "tracer's noise included; image_error_minus_noise removes noise_rel_rmse in quadrature; "
                "image_mean_ratio = mean(mode) / mean(pt); for the cone, RMS and mean over the seeds' "
                "patterns; null when --image-paths is 0");
        if (scene)
        {
            Json ref;
            ref.field("paths", imagePaths).field("noise_rel_rmse", scene->full.noiseRelRmse);
            ref.field("ms", scene->full.image.ms).field("width", imageWidth).field("height", imageHeight);
            ref.field("cloud_pixels", (long long)scene->cloudPixels).field("total_ms", imageMs);
            j.field("image_reference", ref);
        }
        else
            j.null("image_reference");
        std::vector<Json> rows;
        for (const Run& r : runs)
        {
            Json row;
            row.field("mode", r.mode).field("sampler", r.sampler).field("directions", r.directions);
            row.field("downsample", r.downsample).field("relight_ms", r.relightMs).field("error", r.error);
            row.field("error_vs_cone", r.errorVsCone);
            if (scene)
                row.field("image_error", r.image.relRmse)
                    .field("image_error_minus_noise", r.image.relRmseMinusNoise)
                    .field("image_mean_ratio", r.image.meanRatio);
            else
                row.null("image_error").null("image_error_minus_noise").null("image_mean_ratio");
            rows.push_back(row);
        }
        j.field("runs", rows);
        Json summary;
        summary.field("single_ms", singleMs).field("dense_over_normal_relight", denseRatio);
        summary.field("importance_speedup_over_uniform", bestSpeedup).field("speedup_at", speedupAt);
        summary.field("mixture_no_worse_than_importance", mixtureNoWorse).field("mixture_compared", compared);
        summary.field("mixture_over_importance_error_geomean", mixtureRatio);
        if (cheapestOk)
        {
            Json ok;
            ok.field("sampler", cheapestOk->sampler).field("directions", cheapestOk->directions);
            ok.field("downsample", cheapestOk->downsample).field("relight_ms", cheapestOk->relightMs);
            ok.field("error", cheapestOk->error).field("times_single", cheapestOk->relightMs / singleMs);
            summary.field("cheapest_within_1_percent", ok);
        }
        else
            summary.null("cheapest_within_1_percent");
        j.field("summary", summary);
        std::cout << j.str() << std::endl;
    }
    else
    {
        std::printf("%-8s %-10s %5s %5s %12s %12s %14s", "mode", "sampler", "N", "down", "relight ms",
                    "error", "vs converged cone");
        if (scene)
            std::printf(" %12s %12s %11s", "image error", "minus noise", "image ratio");
        std::printf("\n");
        for (const Run& r : runs)
        {
            std::printf("%-8s %-10s %5d %5d %12.1f %12.3e %14.3e", r.mode.c_str(), r.sampler.c_str(),
                        r.directions, r.downsample, r.relightMs, r.error, r.errorVsCone);
            if (scene)
                std::printf(" %11.2f%% %11.2f%% %11.3f", 100.0 * r.image.relRmse,
                            100.0 * r.image.relRmseMinusNoise, r.image.meanRatio);
            std::printf("\n");
        }
        std::printf("\nimportance reaches uniform's error %.1fx faster (at %s)\n", bestSpeedup,
                    speedupAt.c_str());
        std::printf(
            "exact mixture no worse than importance at %d of %d N; error ratio mixture/importance %.3f "
            "(geometric mean over N)\n",
            mixtureNoWorse, compared, mixtureRatio);
        std::printf("a dense field (sigma_t dz = 1e4) relights in %.2fx the normal field's time\n",
                    denseRatio);
        if (cheapestOk)
            std::printf("cheapest cone setting within 1%%: %s N=%d down=%d, %.1f ms = %.2fx single\n",
                        cheapestOk->sampler.c_str(), cheapestOk->directions, cheapestOk->downsample,
                        cheapestOk->relightMs, cheapestOk->relightMs / singleMs);
        if (scene)
            std::printf("image error: physics' small cloud at %d x %d, %zu cloud pixels, %lld paths/pixel "
                        "(tracer noise %.2f %% in rel. RMSE, %.0f ms); the image part took %.1f s\n",
                        imageWidth, imageHeight, scene->cloudPixels, imagePaths,
                        100.0 * scene->full.noiseRelRmse, scene->full.image.ms, imageMs / 1000.0);
    }
    return 0;
}

} // namespace bench
