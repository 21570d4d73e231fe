// Where a WRF grid lies on the Earth (private to the readers; the definitions are at the top of
// <osgClouds/WrfReader>).
#ifndef OSGCLOUDS_WRFPLACEMENT_H
#define OSGCLOUDS_WRFPLACEMENT_H

#include <osgClouds/WrfReader>

#include <cstddef>
#include <string>
#include <vector>

namespace osgClouds
{
namespace wrf
{

struct Placement
{
    double dx = 0.0, dy = 0.0;
    GeoReference geo;
    std::vector<float> lat, lon;
    bool latLonInTime = false;
};

/** Places the grid of step t of the open file nc (ny x nx mass points, DX and DY as given):
 *  false with error set when the file's placement is unusable; warnings go to report. */
bool placeGrid(const std::string& path, int nc, std::size_t t, std::size_t ny, std::size_t nx, double DX,
               double DY, Placement& out, WrfReport& report, std::string& error);
/** Empty when step t's grid lies where placed says (not a moving nest); otherwise the error. */
std::string checkNotMoving(const std::string& path, int nc, std::size_t t, std::size_t ny, std::size_t nx,
                           const Placement& placed, std::string& error);

} // namespace wrf
} // namespace osgClouds

#endif
