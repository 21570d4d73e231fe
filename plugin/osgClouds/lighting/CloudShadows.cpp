/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// Cloud shadows: the definitions are at the top of <osgClouds/CloudShadows>.
#include <osgClouds/CloudShadows>
#include <osgClouds/Shaders>

#include <osg/Shader>

#include <algorithm>
#include <cmath>

namespace osgClouds
{

double CloudShadowMap::lookup(const osg::Vec3d& p) const
{
    if (width <= 0 || height <= 0)
        return 1.0;
    const double ux = p.x() + (planeZ - p.z()) * sunDirection.x() / sunDirection.z();
    const double uy = p.y() + (planeZ - p.z()) * sunDirection.y() / sunDirection.z();
    const double s = (ux - origin.x()) / texel.x(), t = (uy - origin.y()) / texel.y();
    if (!(s >= 0.0 && s <= double(width) && t >= 0.0 && t <= double(height)))
        return 1.0;
    // Bilinear between texel centres, clamped at the edges (GL_LINEAR, CLAMP_TO_EDGE).
    const double fs = std::min(std::max(s - 0.5, 0.0), double(width - 1));
    const double ft = std::min(std::max(t - 0.5, 0.0), double(height - 1));
    const int i0 = int(std::floor(fs)), j0 = int(std::floor(ft));
    const int i1 = std::min(i0 + 1, width - 1), j1 = std::min(j0 + 1, height - 1);
    const double a = fs - i0, b = ft - j0;
    auto at = [this](int i, int j)
    { return double(transmittance[std::size_t(j) * std::size_t(width) + std::size_t(i)]); };
    return (1.0 - b) * ((1.0 - a) * at(i0, j0) + a * at(i1, j0)) +
           b * ((1.0 - a) * at(i0, j1) + a * at(i1, j1));
}

osg::ref_ptr<CloudShadowMap> computeShadowMap(const CloudVolume& volume, const osg::Vec3d& sun, int maxTexels,
                                              const std::atomic<bool>* cancel, std::string& error)
{
    error.clear();
    const VolumeGrid& g = volume.getGrid();
    if (g.voxelCount() == 0 || volume.getExtinction().size() != g.voxelCount())
        error = "computeShadowMap: the volume has no cells";
    else if (!(std::isfinite(sun.x()) && std::isfinite(sun.y()) && std::isfinite(sun.z())) ||
             !(sun.length() > 0.0))
        error = "computeShadowMap: the sun direction is not finite and non-zero";
    else if (!(sun.z() > 0.0))
        error = "computeShadowMap: the sun is not above the horizon";
    else if (maxTexels < 1 || maxTexels > 8192)
        error = "computeShadowMap: maxTexels = " + std::to_string(maxTexels) + " is not in [1, 8192]";
    if (!error.empty())
        return nullptr;

    osg::Vec3d s = sun;
    s.normalize();
    const double minZ = std::sin(2.0 * M_PI / 180.0);
    if (s.z() < minZ)
    {
        // Raised to 2 degrees, keeping the azimuth.
        const double h = std::sqrt(s.x() * s.x() + s.y() * s.y());
        const double c = std::sqrt(1.0 - minZ * minZ);
        s = osg::Vec3d(s.x() / h * c, s.y() / h * c, minZ);
    }
    const osg::BoundingBoxd box = g.bounds();
    const double height = box.zMax() - box.zMin();
    // The footprint and the footprint moved back along the sun by the volume's height: a point of
    // the base plane outside both sees no cell.
    const double offX = -height * s.x() / s.z(), offY = -height * s.y() / s.z();
    osg::ref_ptr<CloudShadowMap> map = new CloudShadowMap;
    const double x0 = std::min(box.xMin(), box.xMin() + offX), x1 = std::max(box.xMax(), box.xMax() + offX);
    const double y0 = std::min(box.yMin(), box.yMin() + offY), y1 = std::max(box.yMax(), box.yMax() + offY);
    // Texels about as fine as the volume's columns, at most maxTexels on the longer side.
    const double cell = std::max({g.dx, g.dy, std::max(x1 - x0, y1 - y0) / double(maxTexels)});
    map->width = std::max(1, std::min(maxTexels, int(std::ceil((x1 - x0) / cell))));
    map->height = std::max(1, std::min(maxTexels, int(std::ceil((y1 - y0) / cell))));
    map->origin = osg::Vec2d(x0, y0);
    map->texel = osg::Vec2d((x1 - x0) / map->width, (y1 - y0) / map->height);
    map->planeZ = box.zMin();
    map->sunDirection = s;
    map->transmittance.assign(std::size_t(map->width) * std::size_t(map->height), 1.0f);
    // A ray from the plane toward the sun leaves the box within this distance.
    const double reach = (height + 1.0) / s.z() + (box.xMax() - box.xMin()) + (box.yMax() - box.yMin());
    for (int j = 0; j < map->height; ++j)
    {
        if (cancel && cancel->load())
        {
            error = "computeShadowMap: cancelled";
            return nullptr;
        }
        for (int i = 0; i < map->width; ++i)
        {
            const osg::Vec3d p(x0 + (i + 0.5) * map->texel.x(), y0 + (j + 0.5) * map->texel.y(), map->planeZ);
            map->transmittance[std::size_t(j) * std::size_t(map->width) + std::size_t(i)] =
                float(std::exp(-volume.opticalDepth(p, p + s * reach)));
        }
    }
    return map;
}

osg::ref_ptr<osg::Shader> cloudsShadowShader()
{
    osg::ref_ptr<osg::Shader> shader =
        new osg::Shader(osg::Shader::FRAGMENT, shaderSource("clouds_shadow.glsl"));
    shader->setName("osgClouds::cloudsShadow");
    return shader;
}

} // namespace osgClouds
