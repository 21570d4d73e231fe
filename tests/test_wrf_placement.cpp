// The WRF reader's placement on the Earth: the real Lambert sample against its great circles,
// synthetic domains of every projection written from Snyder's formulas, bad projections, and a
// moving nest refused.
#include "support/WrfTestUtil.h"

namespace
{
const double kPi = 3.14159265358979323846;
const double kRad = kPi / 180.0;
const double kEarth = 6370000.0; // WRF's sphere

// Great-circle distance on WRF's sphere (haversine: exact on a sphere, sound at these ranges).
double greatCircle(double lat1, double lon1, double lat2, double lon2)
{
    const double a =
        std::pow(std::sin(0.5 * (lat2 - lat1) * kRad), 2.0) +
        std::cos(lat1 * kRad) * std::cos(lat2 * kRad) * std::pow(std::sin(0.5 * (lon2 - lon1) * kRad), 2.0);
    return 2.0 * kEarth * std::asin(std::min(1.0, std::sqrt(a)));
}

// Worst relative difference, over every pair of mass points, between the distance of their cells'
// centres on a grid of spacing dx, dy and the great circle between their XLAT/XLONG.
double worstDistanceError(const std::vector<float>& lat, const std::vector<float>& lon, int nx, int ny,
                          double dx, double dy)
{
    double worst = 0.0;
    const int n = nx * ny;
    for (int a = 0; a < n; ++a)
        for (int b = a + 1; b < n; ++b)
        {
            const double di = double(b % nx - a % nx) * dx, dj = double(b / nx - a / nx) * dy;
            const double grid = std::sqrt(di * di + dj * dj);
            const double earth = greatCircle(lat[a], lon[a], lat[b], lon[b]);
            worst = std::max(worst, std::fabs(grid / earth - 1.0));
        }
    return worst;
}

// The forward and inverse formulas of WRF's projections on its sphere (Snyder, Map Projections -
// A Working Manual, USGS Professional Paper 1395), to write synthetic files.
struct TestProjection
{
    int code = 3; // MAP_PROJ
    double truelat1 = 0.0, standLon = 0.0;

    // Mercator true at truelat1: eqs. 7-1, 7-2 scaled by k0 = cos(phi1). Polar stereographic
    // (north): eqs. 21-5..21-7 with k0 = (1 + sin phi1) / 2. Latitude-longitude: eqs. 12-1, 12-2
    // with phi1 = 0 (DX is a distance at the equator).
    void forward(double lat, double lon, double& x, double& y) const
    {
        const double phi = lat * kRad, dl = (lon - standLon) * kRad, p1 = truelat1 * kRad;
        if (code == 3)
        {
            x = kEarth * std::cos(p1) * dl;
            y = kEarth * std::cos(p1) * std::log(std::tan(0.25 * kPi + 0.5 * phi));
        }
        else if (code == 2)
        {
            const double rho = 2.0 * kEarth * 0.5 * (1.0 + std::sin(p1)) * std::tan(0.25 * kPi - 0.5 * phi);
            x = rho * std::sin(dl);
            y = -rho * std::cos(dl);
        }
        else
        {
            x = kEarth * dl;
            y = kEarth * phi;
        }
    }
    // Inverses: eqs. 7-4, 7-5; 20-14 and 20-16 with c from 21-15; 12-5, 12-6.
    void inverse(double x, double y, double& lat, double& lon) const
    {
        const double p1 = truelat1 * kRad;
        double phi, dl;
        if (code == 3)
        {
            const double r = kEarth * std::cos(p1);
            phi = 0.5 * kPi - 2.0 * std::atan(std::exp(-y / r));
            dl = x / r;
        }
        else if (code == 2)
        {
            const double k0 = 0.5 * (1.0 + std::sin(p1));
            const double c = 2.0 * std::atan(std::hypot(x, y) / (2.0 * kEarth * k0));
            phi = std::asin(std::cos(c));
            dl = std::atan2(x, -y);
        }
        else
        {
            phi = y / kEarth;
            dl = x / kEarth;
        }
        lat = phi / kRad;
        lon = standLon + dl / kRad;
    }
    // The map factor: eq. 7-3 (Mercator), 21-4 at the pole (polar stereographic), 1 / cos(phi)
    // along the parallels and 1 along the meridians (latitude-longitude).
    double mapFactor(double lat, bool yAxis) const
    {
        const double phi = lat * kRad, p1 = truelat1 * kRad;
        if (code == 3)
            return std::cos(p1) / std::cos(phi);
        if (code == 2)
            return (1.0 + std::sin(p1)) / (1.0 + std::sin(phi));
        return yAxis ? 1.0 : 1.0 / std::cos(phi);
    }
};

struct SyntheticGrid
{
    int mapProj = 3;
    TestProjection projection;
    int nx = 24, ny = 6;
    float dx = 20000.0f, dy = 20000.0f;
    double cenLat = 24.5, cenLon = 120.0;
    // Which map factors the file has: none, MAPFAC_M, MAPFAC_M with MAPFAC_U and MAPFAC_V, or
    // MAPFAC_MX and MAPFAC_MY.
    enum Factors
    {
        NO_FACTORS,
        M,
        M_U_V,
        MX_MY
    } factors = M_U_V;
    int steps = 1;
    // A moving nest: XLAT/XLONG with Time, the domain moving east by this much each step.
    double driftPerStep = 0.0;
    bool latLonInTime = false;
};

// A WRF-like file on a projected grid: XLAT/XLONG from the projection's inverse formulas at the
// mass points (the plane's centre at CEN_LAT, CEN_LON), map factors from its formulas, two layers
// of a standard-ish state with cloud water in the lower.
std::string makeProjectedWrf(const std::string& name, const SyntheticGrid& s)
{
    const std::string path = std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/" + name;
    int id = -1;
    EXPECT_EQ(nc_create(path.c_str(), NC_CLOBBER, &id), NC_NOERR);
    const std::size_t nx = std::size_t(s.nx), ny = std::size_t(s.ny), nt = std::size_t(s.steps), nz = 2;
    int t, z, zs, y, x, xs, ys;
    nc_def_dim(id, "Time", nt, &t);
    nc_def_dim(id, "bottom_top", nz, &z);
    nc_def_dim(id, "bottom_top_stag", nz + 1, &zs);
    nc_def_dim(id, "south_north", ny, &y);
    nc_def_dim(id, "west_east", nx, &x);
    nc_def_dim(id, "south_north_stag", ny + 1, &ys);
    nc_def_dim(id, "west_east_stag", nx + 1, &xs);
    const float truelat = float(s.projection.truelat1), stand = float(s.projection.standLon),
                cenLat = float(s.cenLat), cenLon = float(s.cenLon);
    nc_put_att_float(id, NC_GLOBAL, "DX", NC_FLOAT, 1, &s.dx);
    nc_put_att_float(id, NC_GLOBAL, "DY", NC_FLOAT, 1, &s.dy);
    nc_put_att_int(id, NC_GLOBAL, "MAP_PROJ", NC_INT, 1, &s.mapProj);
    nc_put_att_float(id, NC_GLOBAL, "TRUELAT1", NC_FLOAT, 1, &truelat);
    nc_put_att_float(id, NC_GLOBAL, "TRUELAT2", NC_FLOAT, 1, &truelat);
    nc_put_att_float(id, NC_GLOBAL, "STAND_LON", NC_FLOAT, 1, &stand);
    nc_put_att_float(id, NC_GLOBAL, "CEN_LAT", NC_FLOAT, 1, &cenLat);
    nc_put_att_float(id, NC_GLOBAL, "CEN_LON", NC_FLOAT, 1, &cenLon);
    nc_put_att_float(id, NC_GLOBAL, "MOAD_CEN_LAT", NC_FLOAT, 1, &cenLat);
    const int mass[4] = {t, z, y, x}, stag[4] = {t, zs, y, x};
    const int plane[3] = {t, y, x}, uPlane[2] = {y, xs}, vPlane[2] = {ys, x};
    const int geoDims = s.latLonInTime ? 3 : 2;
    const int* geoPlane = s.latLonInTime ? plane : plane + 1;
    int vP, vPB, vT, vPH, vPHB, vQC, vLat, vLon, vM = -1, vU = -1, vV = -1, vMY = -1;
    nc_def_var(id, "P", NC_FLOAT, 4, mass, &vP);
    nc_def_var(id, "PB", NC_FLOAT, 4, mass, &vPB);
    nc_def_var(id, "T", NC_FLOAT, 4, mass, &vT);
    nc_def_var(id, "PH", NC_FLOAT, 4, stag, &vPH);
    nc_def_var(id, "PHB", NC_FLOAT, 4, stag, &vPHB);
    nc_def_var(id, "QCLOUD", NC_FLOAT, 4, mass, &vQC);
    nc_def_var(id, "XLAT", NC_FLOAT, geoDims, geoPlane, &vLat);
    nc_def_var(id, "XLONG", NC_FLOAT, geoDims, geoPlane, &vLon);
    if (s.factors == SyntheticGrid::M || s.factors == SyntheticGrid::M_U_V)
        nc_def_var(id, "MAPFAC_M", NC_FLOAT, 2, plane + 1, &vM);
    if (s.factors == SyntheticGrid::M_U_V)
    {
        nc_def_var(id, "MAPFAC_U", NC_FLOAT, 2, uPlane, &vU);
        nc_def_var(id, "MAPFAC_V", NC_FLOAT, 2, vPlane, &vV);
    }
    if (s.factors == SyntheticGrid::MX_MY)
    {
        nc_def_var(id, "MAPFAC_MX", NC_FLOAT, 2, plane + 1, &vM);
        nc_def_var(id, "MAPFAC_MY", NC_FLOAT, 2, plane + 1, &vMY);
    }
    nc_enddef(id);

    const TestProjection& p = s.projection;
    double xc, yc;
    p.forward(s.cenLat, s.cenLon, xc, yc);
    // The latitude at plane point (i, j) of the grid (fractional indices for staggered points).
    auto at = [&](double i, double j, double shift, double& lat, double& lon)
    {
        p.inverse(xc + shift + (i - 0.5 * double(nx - 1)) * s.dx, yc + (j - 0.5 * double(ny - 1)) * s.dy, lat,
                  lon);
    };
    const std::size_t cells = nz * ny * nx, w = (nz + 1) * ny * nx;
    std::vector<float> P(nt * cells, 0.0f), PB(nt * cells), T(nt * cells, 0.0f), PH(nt * w, 0.0f),
        PHB(nt * w), QC(nt * cells, 0.0f), lat(nt * ny * nx), lon(nt * ny * nx), m(ny * nx), u(ny * (nx + 1)),
        v((ny + 1) * nx), my(ny * nx);
    for (std::size_t c = 0; c < nt * w; ++c)
        PHB[c] = float(9.81 * (500.0 + 1000.0 * double((c / (ny * nx)) % (nz + 1))));
    for (std::size_t c = 0; c < nt * cells; ++c)
    {
        PB[c] = float(90000.0 - 10000.0 * double((c / (ny * nx)) % nz));
        if ((c / (ny * nx)) % nz == 0 && c % 3 == 0)
            QC[c] = 5e-4f;
    }
    for (std::size_t k = 0; k < nt; ++k)
        for (std::size_t j = 0; j < ny; ++j)
            for (std::size_t i = 0; i < nx; ++i)
            {
                double la, lo;
                at(double(i), double(j), s.driftPerStep * double(k), la, lo);
                lat[(k * ny + j) * nx + i] = float(la);
                lon[(k * ny + j) * nx + i] = float(lo);
                if (k == 0)
                {
                    m[j * nx + i] = float(p.mapFactor(la, false));
                    my[j * nx + i] = float(p.mapFactor(la, true));
                }
            }
    for (std::size_t j = 0; j < ny; ++j)
        for (std::size_t i = 0; i <= nx; ++i)
        {
            double la, lo;
            at(double(i) - 0.5, double(j), 0.0, la, lo);
            u[j * (nx + 1) + i] = float(p.mapFactor(la, false));
        }
    for (std::size_t j = 0; j <= ny; ++j)
        for (std::size_t i = 0; i < nx; ++i)
        {
            double la, lo;
            at(double(i), double(j) - 0.5, 0.0, la, lo);
            v[j * nx + i] = float(p.mapFactor(la, true));
        }
    nc_put_var_float(id, vP, P.data());
    nc_put_var_float(id, vPB, PB.data());
    nc_put_var_float(id, vT, T.data());
    nc_put_var_float(id, vPH, PH.data());
    nc_put_var_float(id, vPHB, PHB.data());
    nc_put_var_float(id, vQC, QC.data());
    nc_put_var_float(id, vLat, lat.data()); // a 2-D XLAT takes the first step's
    nc_put_var_float(id, vLon, lon.data());
    if (vM >= 0)
        nc_put_var_float(id, vM, m.data());
    if (vU >= 0)
        nc_put_var_float(id, vU, u.data());
    if (vV >= 0)
        nc_put_var_float(id, vV, v.data());
    if (vMY >= 0)
        nc_put_var_float(id, vMY, my.data());
    nc_close(id);
    return path;
}

// XLAT/XLONG of a file written here (step 0).
void readLatLon(const std::string& path, std::size_t count, std::vector<float>& lat, std::vector<float>& lon)
{
    int id = -1, var = -1;
    ASSERT_EQ(nc_open(path.c_str(), NC_NOWRITE, &id), NC_NOERR);
    std::vector<float> all;
    for (int k = 0; k < 2; ++k)
    {
        ASSERT_EQ(nc_inq_varid(id, k == 0 ? "XLAT" : "XLONG", &var), NC_NOERR);
        int ndims = 0, dims[3];
        nc_inq_varndims(id, var, &ndims);
        nc_inq_vardimid(id, var, dims);
        std::size_t total = 1;
        for (int d = 0; d < ndims; ++d)
        {
            std::size_t len = 0;
            nc_inq_dimlen(id, dims[d], &len);
            total *= len;
        }
        all.resize(total);
        ASSERT_EQ(nc_get_var_float(id, var, all.data()), NC_NOERR);
        (k == 0 ? lat : lon).assign(all.begin(), all.begin() + std::ptrdiff_t(count));
    }
    nc_close(id);
}

// Reads a synthetic file and checks its placement against its great circles; returns the worst
// cell-centre distance error, and the old one (DX x cells) in oldError.
double checkPlacement(const std::string& path, const SyntheticGrid& s, double& oldError, GeoReference& geo)
{
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(path, WrfOptions(), report, error);
    EXPECT_TRUE(v.valid()) << error;
    if (!v.valid())
        return 1.0;
    geo = v->getGeoReference();
    EXPECT_TRUE(geo.valid);
    EXPECT_EQ(geo.projectionCode, s.mapProj);
    EXPECT_EQ(report.geo.projection, geo.projection);
    EXPECT_DOUBLE_EQ(geo.gridDx, double(s.dx));
    EXPECT_DOUBLE_EQ(geo.trueLatitude1, double(float(s.projection.truelat1)));
    EXPECT_DOUBLE_EQ(geo.standardLongitude, double(float(s.projection.standLon)));
    EXPECT_NEAR(geo.originLatitude, s.cenLat, 2e-4);
    EXPECT_NEAR(geo.originLongitude, s.cenLon, 2e-4);
    std::vector<float> lat, lon;
    readLatLon(path, std::size_t(s.nx * s.ny), lat, lon);
    const VolumeGrid& g = v->getGrid();
    EXPECT_EQ(g.nx, s.nx);
    EXPECT_EQ(g.ny, s.ny);
    // The frame is centred on the grid.
    EXPECT_NEAR(g.origin.x(), -0.5 * g.nx * g.dx, 1e-6);
    EXPECT_NEAR(g.origin.y(), -0.5 * g.ny * g.dy, 1e-6);
    oldError = worstDistanceError(lat, lon, s.nx, s.ny, s.dx, s.dy);
    return worstDistanceError(lat, lon, s.nx, s.ny, g.dx, g.dy);
}

/** checkPlacement on a synthetic domain written to file: printed, within 0.5 %, and the old
 *  DX x cells placement at least minOldError off (what the test would have caught). */
void expectPlacedWithin(const char* what, const char* file, const SyntheticGrid& s, double minOldError,
                        GeoReference& geo)
{
    double oldError = 0.0;
    const double worst = checkPlacement(makeProjectedWrf(file, s), s, oldError, geo);
    std::printf("[ wrf      ] %s: worst cell-centre distance error %.4f %% (DX x cells: %.3f %%), %s\n", what,
                100.0 * worst, 100.0 * oldError, geo.summary().c_str());
    EXPECT_LT(worst, 0.005) << what;
    EXPECT_GT(oldError, minOldError) << what << ": DX x cells is off by the map factor";
}
} // namespace

TEST(WrfPlacement, TheLambertSampleMatchesItsGreatCircles)
{
    ASSERT_TRUE(haveFile(kWrf)) << "the WRF sample is missing: " << kWrf << " (tests/data)";
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v = readWrf(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    const GeoReference& geo = v->getGeoReference();
    ASSERT_TRUE(geo.valid);
    EXPECT_EQ(geo.projectionCode, 1);
    EXPECT_EQ(geo.projection, "Lambert conformal");
    EXPECT_DOUBLE_EQ(geo.trueLatitude1, 30.0);
    EXPECT_DOUBLE_EQ(geo.trueLatitude2, 35.0);
    EXPECT_DOUBLE_EQ(geo.standardLongitude, 87.0);
    EXPECT_DOUBLE_EQ(geo.centreLatitude, 30.0);
    EXPECT_DOUBLE_EQ(geo.centreLongitude, 87.0);
    EXPECT_DOUBLE_EQ(geo.moadCentreLatitude, 30.0);
    EXPECT_DOUBLE_EQ(geo.gridDx, 30000.0);
    EXPECT_DOUBLE_EQ(geo.gridDy, 30000.0);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_UX, MAPFAC_VY");
    EXPECT_EQ(report.geo.summary(), geo.summary());
    EXPECT_TRUE(report.warnings.empty()) << report.warnings.front();

    const std::vector<float> lat = readDirect("XLAT", 0, 80), lon = readDirect("XLONG", 0, 80);
    // The frame's origin is the grid's centre: between the four central mass points (columns 4
    // and 5, rows 3 and 4), on STAND_LON, so the rows run east.
    const double midLat = 0.25 * (lat[3 * 10 + 4] + lat[3 * 10 + 5] + lat[4 * 10 + 4] + lat[4 * 10 + 5]);
    const double midLon = 0.25 * (lon[3 * 10 + 4] + lon[3 * 10 + 5] + lon[4 * 10 + 4] + lon[4 * 10 + 5]);
    EXPECT_NEAR(geo.originLatitude, midLat, 1e-3);
    EXPECT_NEAR(geo.originLongitude, midLon, 1e-3);
    EXPECT_NEAR(geo.originLongitude, 87.0, 1e-3);
    EXPECT_NEAR(geo.gridRotation, 0.0, 0.01);
    EXPECT_NEAR(report.centreLatitude, geo.originLatitude, 1e-12);

    const VolumeGrid& g = v->getGrid();
    EXPECT_NEAR(g.dx, 30000.0 / geo.meanMapFactorX, 1e-6);
    // The domain (29..31 N) straddles the first true latitude: m a little below 1 north of it.
    EXPECT_LT(geo.minMapFactor, 1.0);
    EXPECT_GT(geo.maxMapFactor, 1.0);
    EXPECT_LT(geo.maxMapFactor - geo.minMapFactor, 0.002);
    const double worst = worstDistanceError(lat, lon, 10, 8, g.dx, g.dy);
    const double old = worstDistanceError(lat, lon, 10, 8, 30000.0, 30000.0);
    std::printf(
        "[ wrf      ] Lambert sample: worst cell-centre distance error %.4f %% (DX x cells: %.4f %%), "
        "cells %.1f x %.1f m, %s\n",
        100.0 * worst, 100.0 * old, g.dx, g.dy, geo.summary().c_str());
    EXPECT_LT(worst, 0.005);
    EXPECT_LE(worst, old);

    // Every step of the sequence carries it.
    osg::ref_ptr<CloudVolumeSequence> seq = readWrfSequence(kWrf, WrfOptions(), report, error);
    ASSERT_TRUE(seq.valid()) << error;
    for (unsigned t = 0; t < seq->getNumSteps(); ++t)
        EXPECT_EQ(seq->getStep(t)->getGeoReference().summary(), geo.summary());
    EXPECT_EQ(seq->atStep(0.5)->getGeoReference().summary(), geo.summary());
}

TEST(WrfPlacement, MercatorFarFromItsTrueLatitude)
{
    // True at the equator, the domain at 24.5 N: map factors 1.095..1.103. 24 x 6 cells of 20 km
    // on the plane are 438 km x 91 km on the Earth.
    SyntheticGrid s;
    GeoReference geo;
    expectPlacedWithin("Mercator", "mercator.nc", s, 0.05, geo);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_U, MAPFAC_V");
    EXPECT_NEAR(geo.gridRotation, 0.0, 0.01);
    EXPECT_GT(geo.minMapFactor, 1.09);
    EXPECT_LT(geo.maxMapFactor, 1.11);
    WrfReport report;
    std::string error;
    osg::ref_ptr<CloudVolume> v =
        readWrf(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/mercator.nc", WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    const double extent = v->getGrid().nx * v->getGrid().dx;
    EXPECT_GT(std::fabs(extent / (24 * 20000.0) - 1.0), 0.05) << "the extent is DX x cells";
    EXPECT_TRUE(report.warnings.empty());

    // MAPFAC_M alone, and none (the formulas at XLAT): the same spacing.
    for (SyntheticGrid::Factors f : {SyntheticGrid::M, SyntheticGrid::NO_FACTORS})
    {
        SyntheticGrid t = s;
        t.factors = f;
        GeoReference other;
        double old2 = 0.0;
        EXPECT_LT(checkPlacement(makeProjectedWrf("mercator_factors.nc", t), t, old2, other), 0.005);
        EXPECT_NEAR(other.meanMapFactorX, geo.meanMapFactorX, 2e-4);
        EXPECT_NEAR(other.meanMapFactorY, geo.meanMapFactorY, 2e-4);
        EXPECT_EQ(other.scaleSource, f == SyntheticGrid::M ? "MAPFAC_M" : "formulas at XLAT");
    }

    // A domain four times taller spans map factors 1.08..1.12: no regular grid holds that within
    // 0.5 %, and the report says so.
    SyntheticGrid tall = s;
    tall.ny = 24;
    tall.cenLat = 24.0;
    GeoReference tallGeo;
    double tallOld = 0.0;
    const double tallWorst =
        checkPlacement(makeProjectedWrf("mercator_tall.nc", tall), tall, tallOld, tallGeo);
    EXPECT_GT(tallGeo.spacingError, 0.005);
    EXPECT_LT(tallGeo.minMapFactor, 1.085);
    EXPECT_GT(tallGeo.maxMapFactor, 1.11);
    EXPECT_LT(tallWorst, 1.1 * tallGeo.spacingError);
    EXPECT_LT(tallWorst, tallOld);
    v = readWrf(std::string(OSGCLOUDS_TEST_OUTPUT_DIR) + "/mercator_tall.nc", WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_NE(report.warnings[0].find("regular grid"), std::string::npos) << report.warnings[0];
}

TEST(WrfPlacement, PolarStereographic)
{
    // True at 60 N, the domain at 75 N and 25 degrees east of STAND_LON: map factors about 0.95,
    // and the rows turned 25 degrees from east.
    SyntheticGrid s;
    s.mapProj = 2;
    s.projection.code = 2;
    s.projection.truelat1 = 60.0;
    s.projection.standLon = -45.0;
    s.cenLat = 75.0;
    s.cenLon = -20.0;
    s.nx = 12;
    s.ny = 10;
    s.dx = s.dy = 25000.0f;
    s.factors = SyntheticGrid::M;
    GeoReference geo;
    expectPlacedWithin("polar stereographic", "polar.nc", s, 0.04, geo);
    EXPECT_EQ(geo.projection, "polar stereographic");
    EXPECT_LT(geo.maxMapFactor, 0.96);
    // +x is east turned clockwise by the meridians' convergence, lambda - lambda0.
    EXPECT_NEAR(geo.gridRotation, -(s.cenLon - s.projection.standLon), 0.01);
    // Without map factors: the formulas give the same.
    SyntheticGrid bare = s;
    bare.factors = SyntheticGrid::NO_FACTORS;
    GeoReference bareGeo;
    double old2 = 0.0;
    EXPECT_LT(checkPlacement(makeProjectedWrf("polar_bare.nc", bare), bare, old2, bareGeo), 0.005);
    EXPECT_NEAR(bareGeo.meanMapFactorX, geo.meanMapFactorX, 2e-4);
    EXPECT_EQ(bareGeo.scaleSource, "formulas at XLAT");
}

TEST(WrfPlacement, LatitudeLongitude)
{
    // 0.1 degree cells (DX at the equator) at 35 N: the columns are cos(35) DX apart.
    SyntheticGrid s;
    s.mapProj = 6;
    s.projection.code = 6;
    s.projection.truelat1 = 0.0;
    s.projection.standLon = 0.0;
    s.cenLat = 35.0;
    s.cenLon = 10.0;
    s.nx = 20;
    s.ny = 6;
    s.dx = s.dy = float(0.1 * kRad * kEarth);
    s.factors = SyntheticGrid::MX_MY;
    GeoReference geo;
    expectPlacedWithin("latitude-longitude", "latlon.nc", s, 0.15, geo);
    EXPECT_EQ(geo.scaleSource, "MAPFAC_MX, MAPFAC_MY");
    EXPECT_NEAR(geo.meanMapFactorY, 1.0, 1e-6);
    EXPECT_NEAR(1.0 / geo.meanMapFactorX, std::cos(35.0 * kRad), 1e-3);
    SyntheticGrid bare = s;
    bare.factors = SyntheticGrid::NO_FACTORS;
    GeoReference bareGeo;
    double old2 = 0.0;
    EXPECT_LT(checkPlacement(makeProjectedWrf("latlon_bare.nc", bare), bare, old2, bareGeo), 0.005);
    EXPECT_NEAR(bareGeo.meanMapFactorX, geo.meanMapFactorX, 2e-4);
}

TEST(WrfPlacement, BadProjectionsGiveClearErrors)
{
    SyntheticGrid s;
    s.mapProj = 4;
    WrfReport report;
    std::string error;
    const std::string unknown = makeProjectedWrf("map_proj_4.nc", s);
    EXPECT_FALSE(readWrf(unknown, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("map_proj_4.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("MAP_PROJ 4 is not a projection"), std::string::npos) << error;
    EXPECT_FALSE(readWrfSequence(unknown, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("MAP_PROJ 4"), std::string::npos) << error;

    // Mercator true at the pole, and a map factor of 0.
    s.mapProj = 3;
    s.projection.truelat1 = 90.0;
    EXPECT_FALSE(readWrf(makeProjectedWrf("mercator_pole.nc", s), WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("TRUELAT1"), std::string::npos) << error;
    s.projection.truelat1 = 0.0;
    const std::string zero = makeProjectedWrf("mapfac_zero.nc", s);
    {
        int id = -1, var = -1;
        ASSERT_EQ(nc_open(zero.c_str(), NC_WRITE, &id), NC_NOERR);
        ASSERT_EQ(nc_inq_varid(id, "MAPFAC_U", &var), NC_NOERR);
        const std::size_t at[2] = {2, 3};
        const float value = 0.0f;
        nc_put_var1_float(id, var, at, &value);
        nc_close(id);
    }
    EXPECT_FALSE(readWrf(zero, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("MAPFAC_U = 0"), std::string::npos) << error;
    EXPECT_NE(error.find("not a map factor"), std::string::npos) << error;

    // No MAP_PROJ at all (the quirks file): DX and DY as given, not georeferenced, with a warning.
    const std::string plain = makeSyntheticWrf("synthetic_wrf_no_proj.nc");
    osg::ref_ptr<CloudVolume> v = readWrf(plain, WrfOptions(), report, error);
    ASSERT_TRUE(v.valid()) << error;
    EXPECT_FALSE(v->getGeoReference().valid);
    EXPECT_DOUBLE_EQ(v->getGrid().dx, 3000.0);
    ASSERT_EQ(report.warnings.size(), 1u);
    EXPECT_NE(report.warnings[0].find("no MAP_PROJ"), std::string::npos) << report.warnings[0];
}

TEST(WrfSequence, AMovingNestIsRefused)
{
    // XLAT/XLONG with Time, the domain moving 5 km east a step (a quarter of a 20 km cell).
    SyntheticGrid s;
    s.steps = 3;
    s.latLonInTime = true;
    s.driftPerStep = 5000.0;
    const std::string moving = makeProjectedWrf("moving_nest.nc", s);
    WrfReport report;
    std::string error;
    EXPECT_FALSE(readWrfSequence(moving, WrfOptions(), report, error).valid());
    EXPECT_NE(error.find("moving_nest.nc"), std::string::npos) << error;
    EXPECT_NE(error.find("moving nest"), std::string::npos) << error;
    EXPECT_NE(error.find("at step 1"), std::string::npos) << error;
    // Each step alone is placed where it is.
    WrfOptions o;
    o.timeStep = 2;
    osg::ref_ptr<CloudVolume> late = readWrf(moving, o, report, error);
    ASSERT_TRUE(late.valid()) << error;
    osg::ref_ptr<CloudVolume> first = readWrf(moving, WrfOptions(), report, error);
    ASSERT_TRUE(first.valid()) << error;
    const GeoReference &a = first->getGeoReference(), &b = late->getGeoReference();
    const double moved =
        greatCircle(a.originLatitude, a.originLongitude, b.originLatitude, b.originLongitude);
    EXPECT_NEAR(moved, 2.0 * 5000.0 / a.meanMapFactorX, 50.0);
    // XLAT/XLONG with Time that stay put are a fixed domain.
    s.driftPerStep = 0.0;
    osg::ref_ptr<CloudVolumeSequence> fixed =
        readWrfSequence(makeProjectedWrf("fixed_in_time.nc", s), WrfOptions(), report, error);
    ASSERT_TRUE(fixed.valid()) << error;
    EXPECT_EQ(fixed->getNumSteps(), 3u);
}
