/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
#include <osgClouds/CloudEffects>
#include <osgClouds/Optics>

#include <osg/Notify>

#include <algorithm>
#include <cmath>

namespace osgClouds
{

namespace
{
struct PhaseNameEntry
{
    CloudEffects::Phase phase;
    const char* name;
};
const PhaseNameEntry kPhaseNames[] = {{CloudEffects::PHASE_VOLUME, "volume"},
                                      {CloudEffects::PHASE_RAYLEIGH, "rayleigh"},
                                      {CloudEffects::PHASE_RAYLEIGH_MIE, "rayleigh+mie"},
                                      {CloudEffects::PHASE_RAYLEIGH_SCHLICK, "rayleigh+schlick"}};
} // namespace

bool CloudEffects::operator==(const CloudEffects& rhs) const
{
    return multipleScattering == rhs.multipleScattering && phase == rhs.phase &&
           ambientSky == rhs.ambientSky && jitter == rhs.jitter && inCloud == rhs.inCloud &&
           sceneDepth == rhs.sceneDepth;
}

std::string CloudEffects::describe() const
{
    std::string s = multipleScattering ? "multiple-scattering" : "single-scattering";
    s += std::string(" phase=") + phaseName(phase);
    if (ambientSky)
        s += " ambient";
    if (jitter)
        s += " jitter";
    if (inCloud)
        s += " in-cloud";
    if (sceneDepth)
        s += " scene-depth";
    return s;
}

const char* CloudEffects::phaseName(Phase phase)
{
    for (const PhaseNameEntry& e : kPhaseNames)
        if (e.phase == phase)
            return e.name;
    return "unknown";
}

bool CloudEffects::parsePhase(const std::string& name, Phase& phase)
{
    for (const PhaseNameEntry& e : kPhaseNames)
        if (name == e.name)
        {
            phase = e.phase;
            return true;
        }
    return false;
}

namespace
{
// The product's scattered light: photons a relight (LightModel::photons).
const int kDefaultPhotons = 1 << 16;
} // namespace

bool CloudMode::preset(const std::string& name, CloudMode& mode)
{
    CloudMode m;
    m.name = name;
    m.lightModel.mode = LightModel::CONE;
    m.lightModel.sampler = optics::CLOUDS_SAMPLER_SCHLICK;
    m.lightModel.directions = 16;
    m.effects.phase = CloudEffects::PHASE_RAYLEIGH_SCHLICK;
    RenderSettings& r = m.renderSettings;
    r.ambient = 0.1;
    // The default view pass, shared by every mode but naive.
    r.steps = 512;
    r.stepCells = 1.25;
    r.skipEmpty = true;
    r.skipBlock = 4;
    r.tightBounds = true;
    r.earlyExitTransmittance = 0.005;
    r.jitter = true;
    if (name == "naive")
    {
        r.steps = 128;
        r.stepCells = 0.0;
        r.skipEmpty = false;
        r.skipZeroSamples = false;
        r.tightBounds = false;
        r.earlyExitTransmittance = 0.0;
        r.jitter = false;
    }
    // The product's view pass adds multiple-scattering octaves (ReferenceRenderer item 5b; the
    // naive march shades the same way); the paper's modes are as published, without.
    if (name == "default" || name == "naive")
    {
        // Direct light by Beer-Lambert, everything scattered by photons: the split the (phi, F)
        // model of the scattered light reproduces (a slab of optical depth 30: 0.2 % from the path
        // tracer), where the cone's split (the forward peak kept in the beam) leaves the photons a
        // field too anisotropic for it (34 % too bright).
        m.lightModel.mode = LightModel::SINGLE;
        m.lightModel.photons = kDefaultPhotons;
    }
    // The view pass's octaves over the paper's cone light: the product's default before the
    // photons, kept as the baseline the scattered light's price is stated against.
    else if (name == "octaves")
        r.msOctaves = 3;
    else if (name == "rtrc" || name == "cvvr")
    {
        m.lightModel.mode = LightModel::FORWARD;
        m.effects.phase = name == "rtrc" ? CloudEffects::PHASE_RAYLEIGH : CloudEffects::PHASE_RAYLEIGH_MIE;
    }
    else if (name != "default" && name != "paper")
        return false;
    m.effects.jitter = r.jitter;
    mode = m;
    return true;
}

std::vector<std::string> CloudMode::presetNames()
{
    return {"naive", "default", "octaves", "rtrc", "cvvr", "paper"};
}

double schlickGFromK(double k)
{
    const double gMax = std::sqrt(1.55 / 1.65); // where dk/dg = 0: k is monotone below
    k = std::clamp(k, -1.0, 1.0);
    double lo = -gMax, hi = gMax;
    for (int i = 0; i < 200 && hi - lo > 1e-15; ++i)
    {
        const double mid = 0.5 * (lo + hi);
        if (1.55 * mid - 0.55 * mid * mid * mid < k)
            lo = mid;
        else
            hi = mid;
    }
    return 0.5 * (lo + hi);
}

osg::ref_ptr<const CloudVolume> applyPhase(const CloudVolume& volume, CloudEffects::Phase phase)
{
    const PhaseLobes& from = volume.getLobes();
    PhaseLobes lobes = from;
    bool dropWeights = false;
    switch (phase)
    {
    case CloudEffects::PHASE_VOLUME:
        break;
    case CloudEffects::PHASE_RAYLEIGH:
        lobes = PhaseLobes::single(optics::CLOUDS_PHASE_RAYLEIGH);
        dropWeights = true;
        break;
    case CloudEffects::PHASE_RAYLEIGH_MIE:
        for (int l = 0; l < lobes.count; ++l)
            if (lobes.kind[l] == optics::CLOUDS_PHASE_SCHLICK)
            {
                lobes.kind[l] = optics::CLOUDS_PHASE_HG;
                lobes.param[l] = schlickGFromK(lobes.param[l]);
            }
        break;
    case CloudEffects::PHASE_RAYLEIGH_SCHLICK:
        for (int l = 0; l < lobes.count; ++l)
            if (lobes.kind[l] == optics::CLOUDS_PHASE_HG)
            {
                lobes.kind[l] = optics::CLOUDS_PHASE_SCHLICK;
                lobes.param[l] = optics::schlickKFromG(lobes.param[l]);
            }
        break;
    }
    const bool same = lobes.count == from.count && lobes.kind == from.kind && lobes.param == from.param;
    if (same)
        return &volume;

    CloudVolume::Fields f;
    f.grid = volume.getGrid();
    f.extinction = volume.getExtinction();
    f.albedo = volume.getAlbedo();
    f.lobes = lobes;
    f.geo = volume.getGeoReference();
    if (!dropWeights)
        f.phaseWeights = volume.getPhaseWeights();
    CloudVolume::Report report;
    osg::ref_ptr<CloudVolume> out = CloudVolume::create(std::move(f), CloudVolume::REJECT, report);
    if (!out.valid())
    {
        // The fields were accepted once already; only a change of lobes could fail, and the
        // conversions keep every parameter in range.
        OSG_WARN << "[osgClouds::applyPhase] " << report.error << "; keeping the volume's own phase"
                 << std::endl;
        return &volume;
    }
    out->setName(volume.getName());
    return out;
}

} // namespace osgClouds
