// netCDF for the WRF reader (private to the readers): the header guard run before libnetcdf
// opens a file (NetcdfGuard.cpp), and the file access the reader and the placement share.
#ifndef OSGCLOUDS_WRFNETCDF_H
#define OSGCLOUDS_WRFNETCDF_H

#include <netcdf.h>

#include <cstddef>
#include <string>
#include <vector>

namespace osgClouds
{
namespace wrf
{

/** The header of a classic netCDF file (CDF-1, CDF-2, CDF-5), walked before libnetcdf opens it:
 *  every count and every name and attribute it declares must fit in the bytes the file has (the
 *  library allocates what a header declares before it reads it: 2 GB for a corrupt attribute of a
 *  20 kB file, found by fuzz_wrf). Empty when the header is sound or the file is not classic
 *  netCDF; otherwise what is wrong. */
std::string checkClassicHeader(const std::string& path);
/** A netCDF-4 (HDF5) file's length against the end address its superblock gives: empty when it
 *  has the bytes or is not HDF5; otherwise how much is missing. */
std::string checkHdf5Length(const std::string& path);

// The library's message for status, and what an HDF5 error means for a file that opened.
inline std::string ncMessage(int status)
{
    std::string m = nc_strerror(status);
    if (status == NC_EHDFERR || status == NC_ECANTREAD || status == NC_EFILEMETA || status == NC_EDIMMETA ||
        status == NC_EATTMETA || status == NC_EVARMETA)
        m += " (the file is truncated or corrupt)";
    return m;
}

// An open netCDF file, closed on every way out.
struct NcFile
{
    int id = -1;
    ~NcFile()
    {
        if (id >= 0)
            nc_close(id);
    }
};

struct Reader
{
    const std::string& path;
    int nc;
    std::string error;

    bool fail(const std::string& what)
    {
        if (error.empty())
            error = "WRF file " + path + ": " + what;
        return false;
    }

    bool dim(const char* name, std::size_t& length, bool required = true)
    {
        int id;
        if (nc_inq_dimid(nc, name, &id) != NC_NOERR)
            return required ? fail(std::string("no dimension ") + name + " (not a WRF file?)") : false;
        if (nc_inq_dimlen(nc, id, &length) != NC_NOERR)
            return fail(std::string("dimension ") + name + " unreadable");
        if (required && length == 0)
            return fail(std::string("dimension ") + name + " has length 0");
        return true;
    }

    /** Reads variable name at time t into out; its spatial dimensions must be exactly dims (a
     *  leading Time dimension is optional). present = false (and no error) when the variable is
     *  absent and optional. */
    bool field(const char* name, std::size_t t, const std::vector<std::string>& dims, std::vector<float>& out,
               bool required, bool* present = nullptr)
    {
        int var;
        if (nc_inq_varid(nc, name, &var) != NC_NOERR)
        {
            if (present)
                *present = false;
            return required ? fail(std::string("no variable ") + name) : true;
        }
        if (present)
            *present = true;
        int ndims = 0;
        int ids[NC_MAX_VAR_DIMS];
        nc_inq_varndims(nc, var, &ndims);
        nc_inq_vardimid(nc, var, ids);
        std::size_t start[NC_MAX_VAR_DIMS] = {0}, count[NC_MAX_VAR_DIMS] = {0};
        int first = 0;
        char dimName[NC_MAX_NAME + 1];
        if (ndims == int(dims.size()) + 1)
        {
            nc_inq_dimname(nc, ids[0], dimName);
            if (std::string(dimName) != "Time")
                return fail(std::string(name) + "'s first dimension is " + dimName + ", not Time");
            std::size_t nt = 0;
            nc_inq_dimlen(nc, ids[0], &nt);
            if (t >= nt)
                return fail(std::string(name) + " has " + std::to_string(nt) + " time steps, step " +
                            std::to_string(t) + " asked for");
            start[0] = t;
            count[0] = 1;
            first = 1;
        }
        else if (ndims != int(dims.size()))
            return fail(std::string(name) + " has " + std::to_string(ndims) + " dimensions, expected " +
                        std::to_string(dims.size()) + " (or " + std::to_string(dims.size() + 1) +
                        " with Time)");
        std::size_t total = 1;
        for (std::size_t d = 0; d < dims.size(); ++d)
        {
            nc_inq_dimname(nc, ids[first + d], dimName);
            if (dims[d] != dimName)
                return fail(std::string(name) + "'s dimension " + std::to_string(d) + " is " + dimName +
                            ", expected " + dims[d] + " (staggered sizes do not match?)");
            std::size_t len = 0;
            nc_inq_dimlen(nc, ids[first + d], &len);
            count[first + d] = len;
            total *= len;
        }
        out.resize(total);
        const int status = nc_get_vara_float(nc, var, start, count, out.data());
        if (status != NC_NOERR)
            return fail(std::string("cannot read ") + name + ": " + ncMessage(status));
        return true;
    }
};

} // namespace wrf
} // namespace osgClouds

#endif
