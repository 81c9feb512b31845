// NumPy .npy/.npz reading and writing with the project's own small zip reader (zlib for
// deflate and CRC-32), so users' SMPL and pose files load without Python.
//
// Supported: little-endian numeric dtypes (<f4 <f8 <i1..<i8 <u1..<u8 |b1), C or Fortran
// order (values are always returned in C order), stored or deflated zip entries
// (np.savez and np.savez_compressed). Writing produces stored entries (like np.savez).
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

// Throws InputError naming `path` on a missing, truncated or malformed file or an
// unsupported dtype.
NpzArchive ReadNpz(const std::string& path);
// Atomic write (temporary file, then rename).
void WriteNpz(const std::string& path, const NpzArchive& arrays);

// Returns arrays.at(name) after checking its shape against `expected_shape`, where -1
// matches any extent. Throws InputError such as
//   "smpl.npz: array 'shapedirs' has shape (6890, 3) but expected (V, 3, B) = (6890, 3, -1)"
// where `expected_description` is the "(V, 3, B)" part.
const NpyArray& RequireArray(const NpzArchive& arrays,
                             const std::string& path,
                             const std::string& name,
                             const std::vector<int64_t>& expected_shape,
                             const std::string& expected_description);

}  // namespace pina

#endif  // PINA_CERES_IO_NPZ_H_
