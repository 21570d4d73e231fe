/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The view pass's settings: <osgClouds/RenderSettings>.
#include <osgClouds/RenderSettings>

#include "common/Format.h"

#include <cmath>
#include <utility>

namespace osgClouds
{

namespace
{
const int kMaxSteps = 65536;
} // namespace

std::string RenderSettings::validate() const
{
    if (steps < 1 || steps > kMaxSteps)
        return "RenderSettings: steps = " + std::to_string(steps) + " is not in [1, " +
               std::to_string(kMaxSteps) + "]";
    if (!(earlyExitTransmittance >= 0.0 && earlyExitTransmittance <= 1.0))
        return "RenderSettings: earlyExitTransmittance = " + formatNumber(earlyExitTransmittance) +
               " is not in [0, 1]";
    if (!(std::isfinite(ambient) && ambient >= 0.0))
        return "RenderSettings: ambient = " + formatNumber(ambient) + " is not finite and >= 0";
    if (!(std::isfinite(hazeDensity) && hazeDensity >= 0.0 && hazeDensity <= 1.0))
        return "RenderSettings: hazeDensity = " + formatNumber(hazeDensity) +
               " 1/m is not in [0, 1] (3.912 / visibility in metres; 0: no haze)";
    if (!(std::isfinite(hazeScaleHeight) && hazeScaleHeight >= 0.0 && hazeScaleHeight <= 1e6))
        return "RenderSettings: hazeScaleHeight = " + formatNumber(hazeScaleHeight) +
               " m is not in [0, 1e6] (0: uniform air)";
    if (!(detailStrength >= 0.0 && detailStrength <= 1.0))
        return "RenderSettings: detailStrength = " + formatNumber(detailStrength) + " is not in [0, 1]";
    if (!(detailScale >= 1.0 && detailScale <= 1e6))
        return "RenderSettings: detailScale = " + formatNumber(detailScale) + " m is not in [1, 1e6]";
    if (!(std::isfinite(stepCells) && stepCells >= 0.0))
        return "RenderSettings: stepCells = " + formatNumber(stepCells) + " is not finite and >= 0";
    if (msOctaves < 0 || msOctaves > 8)
        return "RenderSettings: msOctaves = " + std::to_string(msOctaves) + " is not in [0, 8]";
    if (scatteredEvery < 1 || scatteredEvery > 64)
        return "RenderSettings: scatteredEvery = " + std::to_string(scatteredEvery) + " is not in [1, 64]";
    for (const auto& f : {std::make_pair("msEnergy", msEnergy), std::make_pair("msExtinction", msExtinction),
                          std::make_pair("msAnisotropy", msAnisotropy)})
        if (!(f.second > 0.0 && f.second <= 1.0))
            return std::string("RenderSettings: ") + f.first + " = " + formatNumber(f.second) +
                   " is not in (0, 1]";
    if (skipBlock < 1 || skipBlock > 64)
        return "RenderSettings: skipBlock = " + std::to_string(skipBlock) + " is not in [1, 64]";
    if (threads < 0 || threads > 1024)
        return "RenderSettings: threads = " + std::to_string(threads) + " is not in [0, 1024]";
    return std::string();
}

} // namespace osgClouds
