// Private to the library (not installed): the scattered light of a relight, traced as photons
// (LightVolume::getScattered(), ScatteredLight in <osgClouds/LightModel>).
#ifndef OSGCLOUDS_SCATTEREDLIGHT_H
#define OSGCLOUDS_SCATTEREDLIGHT_H

#include "lighting/LightInputs.h"
#include "common/WorkerPool.h"

#include <osgClouds/LightVolume>

#include <atomic>
#include <vector>

namespace osgClouds
{

/** What the direct light keeps: each lobe's phase mass inside the forward cone around the beam
 *  (the mass the sweep leaves in the beam); 0 for direct light without forward scattering
 *  (LightModel::SINGLE). */
struct ForwardCone
{
    double mass[kMaxLobes] = {0, 0, 0, 0};
};

/** Traces model.photons photons of sunlight (sun: unit, toward the sun) from their first
 *  scattering out of cone on, and tallies their path lengths on the grid of blocks of
 *  model.photonFactor()^3 cells of volume (or its cells split model.photonRefinement() times on
 *  every axis). Between rounds of photons it checks *cancel and calls
 *  pacer. Returns false when cancelled. */
bool traceScatteredLight(const CloudVolume& volume, const osg::Vec3d& sun, const LightModel& model,
                         const ForwardCone& cone, WorkerPool& pool, const std::atomic<bool>* cancel,
                         LightPacer* pacer, ScatteredLight& out);

/** The scattered light of no light (a sun below the horizon): zeros on the photon grid. */
ScatteredLight darkScatteredLight(const CloudVolume& volume, const LightModel& model);

} // namespace osgClouds

#endif
