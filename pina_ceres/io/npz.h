// NumPy .npy/.npz reading and writing with the project's own small zip reader
// (zlib for deflate and CRC-32), so users' SMPL and pose files load without
// Python.
//
// Supported: little-endian numeric dtypes (<f4 <f8 <i1..<i8 <u1..<u8 |b1), C or
// Fortran order (values are always returned in C order), stored or deflated zip
// entries (np.savez and np.savez_compressed). Writing produces stored entries
// (like np.savez).
#ifndef PINA_CERES_IO_NPZ_H_
#define PINA_CERES_IO_NPZ_H_

#include <cstdint>
#include <map>
#include <string>
#include <vector>

namespace pina {

struct NpyArray {
  std::vector<int64_t> shape;
  std::string dtype = "<f8";   // NumPy descr: as read, or what to write.
  std::vector<double> values;  // C (row-major) order, converted from/to dtype.

  int64_t size() const;
  // "(6890, 3, 10)".
  std::string ShapeString() const;
};

// Array name (without ".npy") to array.
using NpzArchive = std::map<std::string, NpyArray>;

// Throws InputError naming `path` on a missing, truncated or malformed file or
// an unsupported dtype.
NpzArchive ReadNpz(const std::string& path);
// Reads only the arrays named in `names` (those that are absent are simply not
// in the result; use RequireArray). Other entries are neither decompressed nor
// parsed, so a file with extra arrays of unsupported dtypes (e.g. SMPL's string
// 'bs_style') still loads.
NpzArchive ReadNpz(const std::string& path,
                   const std::vector<std::string>& names);
// Atomic write (temporary file, then rename). Each array is converted to its
// `dtype` (CHECK-fails on an unsupported dtype or, for integer dtypes, a value
// that is not an integer in range). Entries are stored uncompressed, without
// zip64.
void WriteNpz(const std::string& path, const NpzArchive& arrays);

// A single .npy file (same dtypes and errors as ReadNpz; atomic write).
NpyArray ReadNpy(const std::string& path);
void WriteNpy(const std::string& path, const NpyArray& array);

// Returns arrays.at(name) after checking its shape against `expected_shape`,
// where -1 matches any extent. Throws InputError such as
//   "smpl.npz: array 'shapedirs' has shape (6890, 3) but expected (V, 3, B) =
//   (6890, 3, -1)"
// where `expected_description` is the "(V, 3, B)" part.
const NpyArray& RequireArray(const NpzArchive& arrays,
                             const std::string& path,
                             const std::string& name,
                             const std::vector<int64_t>& expected_shape,
                             const std::string& expected_description);

// Throws InputError naming `path`, the array and the first bad index unless
// every value of `array` (called `name` in the file) is finite.
void RequireFiniteValues(const NpyArray& array,
                         const std::string& path,
                         const std::string& name);

}  // namespace pina

#endif  // PINA_CERES_IO_NPZ_H_
