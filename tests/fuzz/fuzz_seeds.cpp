// Writes the small seed inputs of the fuzz targets into a directory (one sub-directory per
// target): a cropped copy of the real WRF file (3 x 3 columns, two time steps, the variables the
// reader uses), a 16^3-voxel crop of the real OpenVDB cloud and a small fog ball, and command
// lines and option strings that parse. Small seeds keep each fuzz execution quick; the whole
// real files are replayed by CTest.
//   fuzz_seeds <out dir> <wrfout file> <vdb file>
#include <openvdb/openvdb.h>
#include <netcdf.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

namespace
{
int fail(const std::string& what)
{
    std::fprintf(stderr, "fuzz_seeds: %s\n", what.c_str());
    return 1;
}

void writeText(const std::filesystem::path& path, const std::string& text)
{
    std::ofstream(path, std::ios::binary) << text;
}

// The real file's variables the reader reads, cut to a few columns and time steps.
bool cropWrf(const std::string& in, const std::string& out, std::string& error)
{
    int src = -1, dst = -1;
    if (nc_open(in.c_str(), NC_NOWRITE, &src) != NC_NOERR)
        return (error = "cannot open " + in), false;
    if (nc_create(out.c_str(), NC_CLOBBER, &dst) != NC_NOERR)
        return nc_close(src), (error = "cannot create " + out), false;
    auto cropped = [](const std::string& dim, std::size_t len) -> std::size_t
    {
        if (dim == "Time")
            return std::min<std::size_t>(len, 2);
        if (dim == "west_east" || dim == "south_north")
            return std::min<std::size_t>(len, 3);
        if (dim == "west_east_stag" || dim == "south_north_stag")
            return std::min<std::size_t>(len, 4);
        return len;
    };
    int ndims = 0, nvars = 0, ngatts = 0, unlimited = -1;
    nc_inq(src, &ndims, &nvars, &ngatts, &unlimited);
    std::vector<int> dimMap(static_cast<std::size_t>(ndims), -1);
    std::vector<std::size_t> dimLen(static_cast<std::size_t>(ndims));
    for (int d = 0; d < ndims; ++d)
    {
        char name[NC_MAX_NAME + 1];
        std::size_t len = 0;
        nc_inq_dim(src, d, name, &len);
        dimLen[std::size_t(d)] = cropped(name, len);
        nc_def_dim(dst, name, d == unlimited ? NC_UNLIMITED : dimLen[std::size_t(d)],
                   &dimMap[std::size_t(d)]);
    }
    for (int a = 0; a < ngatts; ++a)
    {
        char name[NC_MAX_NAME + 1];
        nc_inq_attname(src, NC_GLOBAL, a, name);
        nc_copy_att(src, NC_GLOBAL, name, dst, NC_GLOBAL);
    }
    const std::vector<std::string> keep = {"Times", "P",      "PB",     "T",     "PH",
                                           "PHB",   "QVAPOR", "QCLOUD", "QICE",  "QSNOW",
                                           "QRAIN", "QGRAUP", "XLAT",   "XLONG", "HGT"};
    struct Var
    {
        int src, dst;
        std::vector<std::size_t> count;
        nc_type type;
    };
    std::vector<Var> vars;
    for (const std::string& name : keep)
    {
        Var v{};
        if (nc_inq_varid(src, name.c_str(), &v.src) != NC_NOERR)
            continue;
        int nd = 0, natts = 0, dims[NC_MAX_VAR_DIMS];
        nc_inq_var(src, v.src, nullptr, &v.type, &nd, dims, &natts);
        std::vector<int> outDims;
        for (int d = 0; d < nd; ++d)
        {
            outDims.push_back(dimMap[std::size_t(dims[d])]);
            v.count.push_back(dimLen[std::size_t(dims[d])]);
        }
        nc_def_var(dst, name.c_str(), v.type, nd, outDims.data(), &v.dst);
        for (int a = 0; a < natts; ++a)
        {
            char att[NC_MAX_NAME + 1];
            nc_inq_attname(src, v.src, a, att);
            nc_copy_att(src, v.src, att, dst, v.dst);
        }
        vars.push_back(v);
    }
    nc_enddef(dst);
    for (const Var& v : vars)
    {
        std::size_t n = 1, typeSize = 0;
        for (std::size_t c : v.count)
            n *= c;
        nc_inq_type(src, v.type, nullptr, &typeSize);
        std::vector<char> buffer(n * typeSize);
        const std::vector<std::size_t> start(v.count.size(), 0);
        if (nc_get_vara(src, v.src, start.data(), v.count.data(), buffer.data()) != NC_NOERR ||
            nc_put_vara(dst, v.dst, start.data(), v.count.data(), buffer.data()) != NC_NOERR)
        {
            error = "cannot copy a variable";
            nc_close(src);
            nc_close(dst);
            return false;
        }
    }
    nc_close(src);
    return nc_close(dst) == NC_NOERR;
}

// The real cloud's float grid cut to 16^3 voxels around the centre of its active voxels.
bool cropVdb(const std::string& in, const std::string& out, std::string& error)
{
    openvdb::initialize();
    try
    {
        openvdb::io::File file(in);
        file.open();
        openvdb::GridBase::Ptr base = file.readGrid("density");
        file.close();
        openvdb::FloatGrid::Ptr grid = openvdb::gridPtrCast<openvdb::FloatGrid>(base);
        if (!grid)
            return (error = in + ": no float grid density"), false;
        const openvdb::CoordBBox active = grid->evalActiveVoxelBoundingBox();
        const openvdb::Coord lo = active.min(), hi = active.max();
        const openvdb::Coord c((lo.x() + hi.x()) / 2, (lo.y() + hi.y()) / 2, (lo.z() + hi.z()) / 2);
        openvdb::FloatGrid::Ptr cropped = openvdb::FloatGrid::create(0.0f);
        cropped->setName("density");
        cropped->setGridClass(openvdb::GRID_FOG_VOLUME);
        cropped->setTransform(grid->transform().copy());
        openvdb::FloatGrid::ConstAccessor from = grid->getConstAccessor();
        openvdb::FloatGrid::Accessor to = cropped->getAccessor();
        for (int i = -8; i < 8; ++i)
            for (int j = -8; j < 8; ++j)
                for (int k = -8; k < 8; ++k)
                {
                    const openvdb::Coord ijk(c.x() + i, c.y() + j, c.z() + k);
                    if (from.isValueOn(ijk))
                        to.setValue(ijk, from.getValue(ijk));
                }
        openvdb::io::File output(out);
        output.write({cropped});
        output.close();
        return true;
    }
    catch (const std::exception& e)
    {
        error = in + ": " + e.what();
        return false;
    }
}

// A fog ball of radius 5 voxels, density 1 at the centre.
void writeVdb(const std::string& path)
{
    openvdb::initialize();
    openvdb::FloatGrid::Ptr grid = openvdb::FloatGrid::create(0.0f);
    grid->setName("density");
    grid->setGridClass(openvdb::GRID_FOG_VOLUME);
    grid->setTransform(openvdb::math::Transform::createLinearTransform(3.0));
    openvdb::FloatGrid::Accessor acc = grid->getAccessor();
    for (int i = -5; i <= 5; ++i)
        for (int j = -5; j <= 5; ++j)
            for (int k = -5; k <= 5; ++k)
            {
                const double r = std::sqrt(double(i * i + j * j + k * k)) / 5.0;
                if (r < 1.0)
                    acc.setValue(openvdb::Coord(i, j, k), float(1.0 - r));
            }
    openvdb::io::File file(path);
    file.write({grid});
    file.close();
}
} // namespace

int main(int argc, char** argv)
{
    namespace fs = std::filesystem;
    if (argc != 4)
        return fail("usage: fuzz_seeds <out dir> <wrfout file> <vdb file>");
    const fs::path out(argv[1]);
    for (const char* t : {"fuzz_wrf", "fuzz_vdb", "fuzz_plugin_options", "fuzz_demo_args", "fuzz_bench_args"})
        fs::create_directories(out / t);
    std::string error;
    if (!cropWrf(argv[2], (out / "fuzz_wrf" / "cropped.nc").string(), error))
        return fail(error);
    if (!cropVdb(argv[3], (out / "fuzz_vdb" / "cropped.vdb").string(), error))
        return fail(error);
    writeVdb((out / "fuzz_vdb" / "ball.vdb").string());
    writeText(out / "fuzz_plugin_options" / "procedural",
              "seed=7 coverage=0.5 nx=20 ny=20 nz=8 peakExtinction=0.05");
    writeText(out / "fuzz_plugin_options" / "wrf", "time=1.5 levels=40 weatherSpeed=60 species=QCLOUD,QICE");
    writeText(out / "fuzz_plugin_options" / "vdb",
              "grid=density extinctionScale=0.05 up=z downsample=2 g=0.8");
    writeText(out / "fuzz_plugin_options" / "budget", "512 time=all");
    writeText(
        out / "fuzz_demo_args" / "flight",
        "--headless --frames 8 --size 96x54 --date 2026-03-20 --time 06:30 --place toulouse --mode rtrc");
    writeText(out / "fuzz_demo_args" / "coordinates", "--lat 45.5 --lon -73.6 --utc-offset -5 --sun-speed 2 "
                                                      "--visibility 0 --no-shadows --light-priority normal");
    writeText(out / "fuzz_bench_args" / "numbers",
              "--number -3e2 --ranged 0.25 --integer 7 --list 1,2,4,8 --size 64x48 --numbers 0.1,2,3e-3");
    writeText(out / "fuzz_bench_args" / "phase",
              "--phase mix --g 0.85 --beta-rayleigh 0.05 --beta-schlick 0.95 --sampler mixture");
    std::printf("seeds written to %s\n", argv[1]);
    return 0;
}
