// osgclouds_bench render: frames read back and compared, and the view framed on the clouds
// (RenderShared.h).
#include "RenderShared.h"

#include <osgClouds/CloudVolume>
#include <osgClouds/GridSampling>

#include <osg/Image>
#include <osgDB/WriteFile>

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace bench
{
namespace renderbench
{

FloatFrame readFrame(headless::HeadlessViewer& harness)
{
    FloatFrame f;
    osg::ref_ptr<osg::Image> image = harness.readFloat();
    if (!image.valid())
        return f;
    f.width = image->s();
    f.height = image->t();
    f.radiance.resize(std::size_t(f.width) * std::size_t(f.height));
    f.alpha.resize(f.radiance.size());
    for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x)
        {
            const float* px = reinterpret_cast<const float*>(image->data(x, f.height - 1 - y));
            const std::size_t k = std::size_t(y) * std::size_t(f.width) + std::size_t(x);
            f.radiance[k] = px[0];
            f.alpha[k] = px[3];
            f.finite = f.finite && std::isfinite(px[0]) && std::isfinite(px[3]);
        }
    return f;
}

// Relative RMSE of a against ref over the pixels either covers; also the share of pixels covered.
double relativeRmse(const FloatFrame& a, const FloatFrame& ref, double* coverage)
{
    double sum2 = 0.0, sumRef = 0.0;
    std::size_t n = 0;
    for (std::size_t i = 0; i < ref.radiance.size() && i < a.radiance.size(); ++i)
    {
        if (!(ref.alpha[i] > 1e-3f || a.alpha[i] > 1e-3f))
            continue;
        const double d = double(a.radiance[i]) - double(ref.radiance[i]);
        sum2 += d * d;
        sumRef += double(ref.radiance[i]);
        ++n;
    }
    if (coverage)
        *coverage = ref.radiance.empty() ? 0.0 : double(n) / double(ref.radiance.size());
    if (n == 0 || !(sumRef > 0.0))
        return std::numeric_limits<double>::quiet_NaN();
    return std::sqrt(sum2 / double(n)) / (sumRef / double(n));
}

// Share of the pixels whose alpha exceeds 0.01. The clouds draw premultiplied (ONE,
// ONE_MINUS_SRC_ALPHA) into a buffer cleared to alpha 0, so the buffer's alpha is the clouds' own
// 1 - transmittance; the sky is only added by writeComposite.
double cloudFraction(const FloatFrame& f)
{
    std::size_t n = 0;
    for (float a : f.alpha)
        n += a > 0.01f ? 1u : 0u;
    return f.alpha.empty() ? 0.0 : double(n) / double(f.alpha.size());
}

namespace
{
// The procedural field's view direction: north and atan(1.4 / 1.5) = 43.0 degrees down (14 km up
// over the deck, the centre line reaching the ground 15 km ahead).
const osg::Vec3d kViewDirection(0.0, 1.5, -1.4);

// Near and far planes for the grid's box as seen from the eye along unit forward f (the clouds
// draw the box's back faces, so all of it must lie between them): half the eye's distance to the
// box and twice its farthest corner's depth; an eye inside the box gets 1e-5 of that far plane,
// at least 1 m.
void setPlanes(View& v, const osg::Vec3d& f, const osg::BoundingBoxd& grid)
{
    double dMax = 0.0;
    for (unsigned int i = 0; i < 8; ++i)
        dMax = std::max(dMax, (grid.corner(i) - v.eye) * f);
    const osg::Vec3d nearest(std::clamp(v.eye.x(), grid.xMin(), grid.xMax()),
                             std::clamp(v.eye.y(), grid.yMin(), grid.yMax()),
                             std::clamp(v.eye.z(), grid.zMin(), grid.zMax()));
    const double distance = (nearest - v.eye).length();
    v.zFar = std::max(2.0 * dMax, 1.0);
    v.zNear = distance > 0.0 ? 0.5 * distance : std::max(1.0, 1e-5 * v.zFar);
    v.zFar = std::max(v.zFar, 2.0 * v.zNear);
}

// The corners of every cloudy column's span (its cells from the lowest to the highest with
// extinction > 0), world coordinates: the clouds' silhouette, closer than their box's corners
// (a deck's box reaches down to its lowest cloud anywhere, a round cloud's box has empty corners).
std::vector<osg::Vec3d> cloudyColumnCorners(const CloudVolume& volume)
{
    const VolumeGrid& g = volume.getGrid();
    const std::vector<float>& sigma = volume.getExtinction();
    const osg::Vec3d o = g.origin;
    std::vector<osg::Vec3d> points;
    for (int j = 0; j < g.ny; ++j)
        for (int i = 0; i < g.nx; ++i)
        {
            int k0 = -1, k1 = -1;
            for (int k = 0; k < g.nz; ++k)
                if (sigma[g.index(i, j, k)] > 0.0f)
                {
                    if (k0 < 0)
                        k0 = k;
                    k1 = k;
                }
            if (k0 < 0)
                continue;
            for (int c = 0; c < 8; ++c)
                points.push_back(osg::Vec3d(o.x() + double(i + (c & 1)) * g.dx,
                                            o.y() + double(j + ((c >> 1) & 1)) * g.dy,
                                            o.z() + g.zLevels[std::size_t((c & 4) ? k1 + 1 : k0)]));
        }
    return points;
}

// The view along direction dir in which points span the frame's height (less a margin of 3 %),
// centred across, whatever their aspect: a tall narrow cloud is seen whole; a flat deck, its near
// edge far wider than the frame at this angle, fills the frame from its near edge to its far one
// and loses its sides, at most three quarters of its width (a ribbon keeps a quarter). With the
// camera's axes r (right), u (up), f (forward) and the eye at (a, b, z) along them, point p is in
// the frame when |p.r - a| <= tx (p.f - z) and |p.u - b| <= ty (p.f - z): some b holds every point
// while z <= (min(p.u + ty p.f) - max(p.u - ty p.f)) / (2 ty), and some a likewise; the eye takes
// the largest z at which b exists and a frame four times as wide would hold every point (tx times
// 4), a and b the middle of their intervals there.
View framePoints(const std::vector<osg::Vec3d>& points, const osg::Vec3d& dir, double fovyDeg, double aspect)
{
    const osg::Vec3d up(0.0, 0.0, 1.0);
    osg::Vec3d f = dir;
    f.normalize();
    osg::Vec3d r = f ^ up;
    r.normalize();
    const osg::Vec3d u = r ^ f;
    const double ty = std::tan(0.5 * osg::DegreesToRadians(fovyDeg)) / 1.03, tx = ty * aspect;
    auto eyeZ = [&](const osg::Vec3d& axis, double t)
    {
        double lo = std::numeric_limits<double>::max(), hi = -lo;
        for (const osg::Vec3d& p : points)
        {
            lo = std::min(lo, p * axis + t * (p * f));
            hi = std::max(hi, p * axis - t * (p * f));
        }
        return (lo - hi) / (2.0 * t);
    };
    const double z = std::min(eyeZ(r, 4.0 * tx), eyeZ(u, ty));
    auto middle = [&](const osg::Vec3d& axis, double t)
    {
        double lo = -std::numeric_limits<double>::max(), hi = -lo;
        for (const osg::Vec3d& p : points)
        {
            lo = std::max(lo, p * axis - t * (p * f - z));
            hi = std::min(hi, p * axis + t * (p * f - z));
        }
        return 0.5 * (lo + hi);
    };
    osg::BoundingBoxd box;
    for (const osg::Vec3d& p : points)
        box.expandBy(p);
    View v;
    v.fovyDeg = fovyDeg;
    v.eye = r * middle(r, tx) + u * middle(u, ty) + f * z;
    v.center = v.eye + f * (box.center() * f - z);
    return v;
}

} // namespace

// The view of the volume drawn. The procedural field keeps the bench's fixed view (14 km up over
// the deck, 43 degrees down) so that its figures stay comparable from run to run; a file is seen
// from the same direction, framed on its cloudy cells (extinction > 0) or, with none, its grid.
View makeView(const CloudVolume& volume, const ProceduralCumulusParams* field, double aspect)
{
    const osg::BoundingBoxd grid = volume.getGrid().bounds();
    View v;
    if (field)
    {
        const double H = field->height;
        v.eye = osg::Vec3d(0.0, -0.25 * field->sizeY, 1.4 * H);
        v.center = osg::Vec3d(0.0, v.eye.y() + 1.5 * H, 0.0);
        v.framed = "field";
        v.box = grid;
    }
    else
    {
        std::vector<osg::Vec3d> points = cloudyColumnCorners(volume);
        v.framed = "clouds";
        v.box = occupiedBox(volume);
        if (points.empty() || !v.box.valid())
        {
            points.clear();
            for (unsigned int i = 0; i < 8; ++i)
                points.push_back(grid.corner(i));
            v.framed = "grid";
            v.box = grid;
        }
        else
        {
            // occupiedBox is in the volume's local frame, from the grid's lowest corner.
            v.box._min += grid._min;
            v.box._max += grid._min;
        }
        const View framed = framePoints(points, kViewDirection, v.fovyDeg, aspect);
        v.eye = framed.eye;
        v.center = framed.center;
    }
    osg::Vec3d f = v.center - v.eye;
    f.normalize();
    setPlanes(v, f, grid);
    return v;
}

// The frame over a plain sky, 8-bit, for looking at (radiance relative to I0 = 1, times 2.5 so
// the sunlit tops are near white).
bool writeComposite(const FloatFrame& f, const std::string& path)
{
    osg::ref_ptr<osg::Image> image = new osg::Image;
    image->allocateImage(f.width, f.height, 1, GL_RGB, GL_UNSIGNED_BYTE);
    const float sky[3] = {0.36f, 0.52f, 0.78f};
    for (int y = 0; y < f.height; ++y)
        for (int x = 0; x < f.width; ++x)
        {
            const std::size_t k = std::size_t(y) * std::size_t(f.width) + std::size_t(x);
            unsigned char* px = image->data(x, f.height - 1 - y);
            for (int c = 0; c < 3; ++c)
            {
                const float v = 2.5f * f.radiance[k] + (1.0f - f.alpha[k]) * sky[c];
                px[c] = static_cast<unsigned char>(std::clamp(v, 0.0f, 1.0f) * 255.0f + 0.5f);
            }
        }
    std::string error;
    if (!headless::HeadlessViewer::writeImage(*image, path, &error))
    {
        std::cerr << "osgclouds_bench render: " << error << std::endl;
        return false;
    }
    return true;
}

void progress(const RenderOptions& o, const std::string& text)
{
    if (!o.quiet)
        std::cerr << "[render] " << text << std::endl;
}

} // namespace renderbench
} // namespace bench
