/* -*-c++-*- osgClouds - volumetric clouds for OpenSceneGraph */
// The netCDF header guard of the WRF reader: WrfNetcdf.h.
#include "WrfNetcdf.h"

#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <sstream>
#include <utility>

namespace osgClouds
{
namespace wrf
{

namespace
{
// The header of a classic netCDF file (CDF-1, CDF-2, CDF-5), walked before libnetcdf opens it:
// every count and every name and attribute it declares must fit in the bytes the file has. The
// library allocates what a header declares before it reads it (2 GB for a corrupt attribute of a
// 20 kB file, found by fuzz_wrf). Empty when the header is sound or the file is not classic
// netCDF (netCDF-4 files are HDF5, left to the library); otherwise what is wrong.
class ClassicHeader
{
public:
    /** bytes: the start of a file of fileSize bytes. */
    ClassicHeader(std::vector<unsigned char> bytes, std::uint64_t fileSize)
        : _b(std::move(bytes)), _size(fileSize)
    {
    }

    /** True when check() ran out of the bytes given before the header's end. */
    bool stopped() const { return _stopped; }

    std::string check()
    {
        if (_b.size() < 4 || _b[0] != 'C' || _b[1] != 'D' || _b[2] != 'F')
            return std::string();
        const int version = _b[3];
        if (version != 1 && version != 2 && version != 5)
            return "not a netCDF version it knows (CDF-" + std::to_string(version) + ")";
        _wide = version == 5;
        _pos = 4;
        std::uint64_t value = 0;
        if (!count(value)) // numrecs
            return _error;
        if (!list(0x0A,
                  [this]
                  {
                      std::uint64_t length = 0;
                      return name() && count(length);
                  }))
            return _error;
        if (!attributes())
            return _error;
        if (!list(0x0B,
                  [this, version]
                  {
                      std::uint64_t dims = 0, dim = 0, size = 0, type = 0, begin = 0;
                      if (!name() || !count(dims) || !fits(dims, _wide ? 8u : 4u, "a variable's dimensions"))
                          return false;
                      for (std::uint64_t d = 0; d < dims; ++d)
                          if (!count(dim))
                              return false;
                      return attributes() && word(type) && count(size) &&
                             (version == 1 ? word(begin) : quad(begin));
                  }))
            return _error;
        return std::string();
    }

private:
    bool fail(const std::string& what)
    {
        _error = "corrupt netCDF header at byte " + std::to_string(_pos) + ": " + what;
        return false;
    }
    // The walk reached the end of the bytes read, short of the file's end: sound so far.
    bool stop()
    {
        _error.clear();
        _stopped = true;
        return false;
    }
    bool word(std::uint64_t& v)
    {
        if (_b.size() - _pos < 4)
            return _b.size() < _size ? stop() : fail("the file ends inside the header");
        v = (std::uint64_t(_b[_pos]) << 24) | (std::uint64_t(_b[_pos + 1]) << 16) |
            (std::uint64_t(_b[_pos + 2]) << 8) | std::uint64_t(_b[_pos + 3]);
        _pos += 4;
        return true;
    }
    bool quad(std::uint64_t& v)
    {
        std::uint64_t hi = 0, lo = 0;
        if (!word(hi) || !word(lo))
            return false;
        v = (hi << 32) | lo;
        return true;
    }
    bool count(std::uint64_t& v) { return _wide ? quad(v) : word(v); }
    // n items of at least itemBytes each must fit in what is left.
    bool fits(std::uint64_t n, std::uint64_t itemBytes, const char* what)
    {
        const std::uint64_t left = _size - _pos;
        if (itemBytes > 0 && n > left / itemBytes)
            return fail(std::string(what) + " declare " + std::to_string(n) + " items, more than the " +
                        std::to_string(left) + " bytes left hold");
        return true;
    }
    bool skipPadded(std::uint64_t bytes, const char* what)
    {
        const std::uint64_t padded = (bytes + 3u) / 4u * 4u;
        if (bytes > _size - _pos || padded > _size - _pos)
            return fail(std::string(what) + " of " + std::to_string(bytes) +
                        " bytes runs past the end of the file (" + std::to_string(_size) + " bytes)");
        if (padded > _b.size() - _pos)
            return stop();
        _pos += std::size_t(padded);
        return true;
    }
    bool name()
    {
        std::uint64_t length = 0;
        return count(length) && skipPadded(length, "a name");
    }
    // ABSENT (two zeros) or tag, count, items.
    template <class Item> bool list(std::uint64_t tag, Item item)
    {
        std::uint64_t t = 0, n = 0;
        if (!word(t) || !count(n))
            return false;
        if (t == 0 && n == 0)
            return true;
        if (t != tag)
            return fail("an unknown list tag " + std::to_string(t));
        if (!fits(n, 8u, "a list"))
            return false;
        for (std::uint64_t i = 0; i < n; ++i)
            if (!item())
                return false;
        return true;
    }
    bool attributes()
    {
        return list(0x0C,
                    [this]
                    {
                        std::uint64_t type = 0, n = 0;
                        if (!name() || !word(type) || !count(n))
                            return false;
                        static const std::uint64_t sizes[12] = {0, 1, 1, 2, 4, 4, 8, 1, 2, 4, 8, 8};
                        if (type < 1 || type > (_wide ? 11u : 6u))
                            return fail("an attribute of unknown type " + std::to_string(type));
                        if (!fits(n, sizes[type], "an attribute's values"))
                            return false;
                        return skipPadded(n * sizes[type], "an attribute");
                    });
    }

    std::vector<unsigned char> _b;
    std::uint64_t _size = 0;
    std::size_t _pos = 0;
    bool _wide = false;
    bool _stopped = false;
    std::string _error;
};
} // namespace

// Only the header is read: it ends before the first variable's data (the real WRF sample's is
// 38 kB). The first megabyte, and up to 16 MB when the header goes on past it; a longer header is
// walked as far as that and the rest left to the library.
const std::size_t kHeaderBytes[] = {std::size_t(1) << 20, std::size_t(16) << 20};

std::string checkClassicHeader(const std::string& path)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        return std::string(); // nc_open says why
    std::uint64_t size = 0;
    if (std::fseek(f, 0, SEEK_END) == 0)
    {
        const long end = std::ftell(f);
        size = end > 0 ? std::uint64_t(end) : 0;
    }
    std::string result;
    for (std::size_t limit : kHeaderBytes)
    {
        std::vector<unsigned char> bytes(std::size_t(std::min<std::uint64_t>(size, limit)));
        std::rewind(f);
        bytes.resize(std::fread(bytes.data(), 1, bytes.size(), f));
        ClassicHeader header(std::move(bytes), size);
        result = header.check();
        if (!header.stopped())
            break;
    }
    std::fclose(f);
    return result;
}

// A netCDF-4 file is HDF5: its superblock (at byte 0, or 512, 1024, ... after a user block) gives
// the file's end address (HDF5 File Format Specification, section II.A, superblock versions 0 to
// 3). Empty when the file has as many bytes or is not HDF5; otherwise it is truncated, and the
// message says by how much. The library would only say "HDF error" when it reads past the end.
std::string checkHdf5Length(const std::string& path)
{
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f)
        return std::string();
    std::uint64_t size = 0;
    if (std::fseek(f, 0, SEEK_END) == 0)
    {
        const long end = std::ftell(f);
        size = end > 0 ? std::uint64_t(end) : 0;
    }
    static const unsigned char signature[8] = {0x89, 'H', 'D', 'F', '\r', '\n', 0x1a, '\n'};
    std::string result;
    for (std::uint64_t at = 0; at + 8 <= size; at = at == 0 ? 512 : 2 * at)
    {
        unsigned char b[64] = {0};
        if (std::fseek(f, long(at), SEEK_SET) != 0)
            break;
        const std::size_t got = std::fread(b, 1, sizeof(b), f);
        if (got < 8 || std::memcmp(b, signature, 8) != 0)
            continue;
        const int version = b[8];
        std::size_t offsets = 0, first = 0;
        if (version == 0 || version == 1)
        {
            offsets = b[13];
            first = version == 0 ? 24 : 28;
        }
        else if (version == 2 || version == 3)
        {
            offsets = b[9];
            first = 12;
        }
        if ((offsets != 2 && offsets != 4 && offsets != 8) || first + 3 * offsets > got)
            break; // not a superblock the check knows: the library says what it can
        auto address = [&b, offsets](std::size_t from)
        {
            std::uint64_t v = 0;
            for (std::size_t k = 0; k < offsets; ++k)
                v |= std::uint64_t(b[from + k]) << (8 * k);
            return v;
        };
        const std::uint64_t undefined =
            offsets == 8 ? ~std::uint64_t(0) : (std::uint64_t(1) << (8 * offsets)) - 1;
        const std::uint64_t base = address(first), end = address(first + 2 * offsets);
        if (base != undefined && end != undefined && end <= ~std::uint64_t(0) - base && base + end > size)
            result = "truncated: the file has " + std::to_string(size) +
                     " bytes, its HDF5 (netCDF-4) superblock says " + std::to_string(base + end) + " (" +
                     std::to_string(base + end - size) + " missing: cut short in a copy or a download?)";
        break;
    }
    std::fclose(f);
    return result;
}

} // namespace wrf
} // namespace osgClouds
