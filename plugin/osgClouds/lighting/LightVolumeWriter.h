// The lighting's own access to a LightVolume before it is shared (private to the node kit):
// computeLight times it, the LightingEngine averages its scattered light with the light before,
// adds the shadow table of the same sun and numbers it, then publishes it; nothing writes it after.
#ifndef OSGCLOUDS_LIGHT_VOLUME_WRITER_H
#define OSGCLOUDS_LIGHT_VOLUME_WRITER_H

#include <osgClouds/LightVolume>

namespace osgClouds
{

class LightVolumeWriter
{
public:
    static ScatteredLight& scattered(LightVolume& light) { return light._scattered; }
    static void setComputeMs(LightVolume& light, double ms) { light._computeMs = ms; }
    static void setGeneration(LightVolume& light, std::uint64_t generation)
    {
        light._generation = generation;
    }
    static void setShadowMap(LightVolume& light, const CloudShadowMap* map) { light._shadowMap = map; }
};

} // namespace osgClouds

#endif
