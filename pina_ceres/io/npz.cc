// NumPy .npy parsing/serialization and a minimal zip container (local file
// headers, central directory, stored and raw-deflate entries, CRC-32 checks)
// for .npz archives.
#include "pina_ceres/io/npz.h"

#include <glog/logging.h>
#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <set>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

constexpr char kNpyMagic[] = "\x93NUMPY";
constexpr size_t kNpyMagicSize = 6;
constexpr uint32_t kLocalHeaderSignature = 0x04034b50;
constexpr uint32_t kCentralHeaderSignature = 0x02014b50;
constexpr uint32_t kEndOfCentralDirectorySignature = 0x06054b50;
constexpr uint32_t kZip64EndOfCentralDirectoryLocatorSignature = 0x07064b50;
constexpr size_t kLocalHeaderSize = 30;
constexpr size_t kCentralHeaderSize = 46;
constexpr size_t kEndOfCentralDirectorySize = 22;
constexpr uint16_t kZip64ExtraFieldId = 0x0001;
constexpr uint16_t kMethodStored = 0;
constexpr uint16_t kMethodDeflate = 8;
constexpr char kSupportedDtypes[] =
    "<f4 <f8 <i1 <i2 <i4 <i8 <u1 <u2 <u4 <u8 |b1 |i1 |u1";

// Array values are copied with memcpy, which assumes a little-endian host (as
// .npy '<').
bool HostIsLittleEndian() {
  const uint16_t one = 1;
  unsigned char first_byte;
  std::memcpy(&first_byte, &one, 1);
  return first_byte == 1;
}

// ---------------------------------------------------------------------------------------
// dtypes

enum class DtypeKind { kFloat, kSigned, kUnsigned, kBool };

struct Dtype {
  DtypeKind kind;
  int item_size;
};

// False for anything but the little-endian numeric dtypes listed in
// kSupportedDtypes.
bool ParseDtype(const std::string& descr, Dtype* dtype) {
  if (descr.size() < 3) return false;
  const char order = descr[0];
  const char kind = descr[1];
  const std::string size_text = descr.substr(2);
  if (size_text.size() != 1 ||
      !std::isdigit(static_cast<unsigned char>(size_text[0]))) {
    return false;
  }
  const int size = size_text[0] - '0';
  // One-byte types have no byte order ('|'); NumPy also accepts '<' for them.
  if (size == 1) {
    if (order != '|' && order != '<') return false;
  } else if (order != '<') {
    return false;
  }
  switch (kind) {
    case 'f':
      if (size != 4 && size != 8) return false;
      *dtype = {DtypeKind::kFloat, size};
      return true;
    case 'i':
    case 'u':
      if (size != 1 && size != 2 && size != 4 && size != 8) return false;
      *dtype = {kind == 'i' ? DtypeKind::kSigned : DtypeKind::kUnsigned, size};
      return true;
    case 'b':
      if (size != 1) return false;
      *dtype = {DtypeKind::kBool, 1};
      return true;
    default:
      return false;
  }
}

template <typename Stored>
void DecodeAs(const char* data, int64_t count, double* values) {
  for (int64_t i = 0; i < count; ++i) {
    Stored value;
    std::memcpy(&value, data + i * sizeof(Stored), sizeof(Stored));
    values[i] = static_cast<double>(value);
  }
}

void DecodeValues(const Dtype& dtype,
                  const char* data,
                  int64_t count,
                  double* values) {
  switch (dtype.kind) {
    case DtypeKind::kFloat:
      if (dtype.item_size == 4) return DecodeAs<float>(data, count, values);
      return DecodeAs<double>(data, count, values);
    case DtypeKind::kSigned:
      if (dtype.item_size == 1) return DecodeAs<int8_t>(data, count, values);
      if (dtype.item_size == 2) return DecodeAs<int16_t>(data, count, values);
      if (dtype.item_size == 4) return DecodeAs<int32_t>(data, count, values);
      return DecodeAs<int64_t>(data, count, values);
    case DtypeKind::kUnsigned:
      if (dtype.item_size == 1) return DecodeAs<uint8_t>(data, count, values);
      if (dtype.item_size == 2) return DecodeAs<uint16_t>(data, count, values);
      if (dtype.item_size == 4) return DecodeAs<uint32_t>(data, count, values);
      return DecodeAs<uint64_t>(data, count, values);
    case DtypeKind::kBool:
      for (int64_t i = 0; i < count; ++i) values[i] = data[i] != 0 ? 1.0 : 0.0;
      return;
  }
}

// Integer dtypes only hold integers in their range; anything else is a
// programmer error.
template <typename Stored>
void EncodeAs(const std::vector<double>& values,
              const std::string& descr,
              char* data) {
  for (size_t i = 0; i < values.size(); ++i) {
    const double value = values[i];
    if constexpr (std::is_integral_v<Stored>) {
      // 2^(bits) bounds are exact in double, unlike
      // numeric_limits<int64_t>::max().
      constexpr int kBits = std::numeric_limits<Stored>::digits;
      const double upper = std::ldexp(1.0, kBits);
      const double lower = std::is_signed_v<Stored> ? -upper : 0.0;
      CHECK(std::isfinite(value) && value == std::floor(value) &&
            value >= lower && value < upper)
          << "value " << value << " at index " << i << " does not fit dtype "
          << descr;
    }
    const Stored stored = static_cast<Stored>(value);
    std::memcpy(data + i * sizeof(Stored), &stored, sizeof(Stored));
  }
}

void EncodeValues(const Dtype& dtype,
                  const std::string& descr,
                  const std::vector<double>& values,
                  char* data) {
  switch (dtype.kind) {
    case DtypeKind::kFloat:
      if (dtype.item_size == 4) return EncodeAs<float>(values, descr, data);
      return EncodeAs<double>(values, descr, data);
    case DtypeKind::kSigned:
      if (dtype.item_size == 1) return EncodeAs<int8_t>(values, descr, data);
      if (dtype.item_size == 2) return EncodeAs<int16_t>(values, descr, data);
      if (dtype.item_size == 4) return EncodeAs<int32_t>(values, descr, data);
      return EncodeAs<int64_t>(values, descr, data);
    case DtypeKind::kUnsigned:
      if (dtype.item_size == 1) return EncodeAs<uint8_t>(values, descr, data);
      if (dtype.item_size == 2) return EncodeAs<uint16_t>(values, descr, data);
      if (dtype.item_size == 4) return EncodeAs<uint32_t>(values, descr, data);
      return EncodeAs<uint64_t>(values, descr, data);
    case DtypeKind::kBool:
      for (size_t i = 0; i < values.size(); ++i) {
        CHECK(values[i] == 0.0 || values[i] == 1.0)
            << "value " << values[i] << " at index " << i << " is not a bool";
        data[i] = values[i] != 0.0 ? 1 : 0;
      }
      return;
  }
}

std::string FormatShape(const std::vector<int64_t>& shape) {
  std::string text = "(";
  for (size_t i = 0; i < shape.size(); ++i) {
    if (i > 0) text += ", ";
    text += std::to_string(shape[i]);
  }
  if (shape.size() == 1) text += ",";  // NumPy's one-element tuple.
  return text + ")";
}

// ---------------------------------------------------------------------------------------
// .npy header: a Python dict literal such as
//   {'descr': '<f8', 'fortran_order': False, 'shape': (6890, 3), }

class NpyHeaderParser {
 public:
  NpyHeaderParser(const std::string& text, const std::string& context)
      : text_(text), context_(context) {}

  void Parse(std::string* descr,
             bool* fortran_order,
             std::vector<int64_t>* shape) {
    bool has_descr = false, has_fortran_order = false, has_shape = false;
    Expect('{');
    while (true) {
      SkipSpace();
      if (Peek() == '}') {
        ++pos_;
        break;
      }
      const std::string key = ParseString();
      Expect(':');
      SkipSpace();
      if (key == "descr") {
        if (Peek() != '\'' && Peek() != '"') {
          Fail(
              "'descr' is not a simple dtype string (structured dtypes are not "
              "supported)");
        }
        *descr = ParseString();
        has_descr = true;
      } else if (key == "fortran_order") {
        *fortran_order = ParseBool();
        has_fortran_order = true;
      } else if (key == "shape") {
        *shape = ParseTuple();
        has_shape = true;
      } else {
        Fail("unexpected key '" + key + "'");
      }
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != '}') {
        Fail("expected ',' or '}'");
      }
    }
    SkipSpace();
    if (pos_ != text_.size()) Fail("trailing characters after the dict");
    if (!has_descr || !has_fortran_order || !has_shape) {
      Fail("missing 'descr', 'fortran_order' or 'shape'");
    }
  }

 private:
  [[noreturn]] void Fail(const std::string& what) const {
    throw InputError(StrCat(context_,
                            ": malformed .npy header (",
                            what,
                            " at character ",
                            pos_,
                            "): ",
                            text_));
  }
  char Peek() const { return pos_ < text_.size() ? text_[pos_] : '\0'; }
  void SkipSpace() {
    while (pos_ < text_.size() &&
           std::isspace(static_cast<unsigned char>(text_[pos_]))) {
      ++pos_;
    }
  }
  void Expect(char c) {
    SkipSpace();
    if (Peek() != c) Fail(std::string("expected '") + c + "'");
    ++pos_;
  }
  std::string ParseString() {
    SkipSpace();
    const char quote = Peek();
    if (quote != '\'' && quote != '"') Fail("expected a string");
    const size_t end = text_.find(quote, pos_ + 1);
    if (end == std::string::npos) Fail("unterminated string");
    std::string value = text_.substr(pos_ + 1, end - pos_ - 1);
    pos_ = end + 1;
    return value;
  }
  bool ParseBool() {
    if (text_.compare(pos_, 4, "True") == 0) {
      pos_ += 4;
      return true;
    }
    if (text_.compare(pos_, 5, "False") == 0) {
      pos_ += 5;
      return false;
    }
    Fail("expected True or False");
  }
  std::vector<int64_t> ParseTuple() {
    std::vector<int64_t> values;
    Expect('(');
    while (true) {
      SkipSpace();
      if (Peek() == ')') {
        ++pos_;
        return values;
      }
      if (!std::isdigit(static_cast<unsigned char>(Peek())))
        Fail("expected an extent");
      int64_t value = 0;
      while (std::isdigit(static_cast<unsigned char>(Peek()))) {
        if (value > (std::numeric_limits<int64_t>::max() - 9) / 10)
          Fail("extent too large");
        value = 10 * value + (text_[pos_++] - '0');
      }
      if (Peek() == 'L') ++pos_;  // Python 2 long suffix written by old NumPy.
      values.push_back(value);
      SkipSpace();
      if (Peek() == ',') {
        ++pos_;
      } else if (Peek() != ')') {
        Fail("expected ',' or ')'");
      }
    }
  }

  const std::string& text_;
  const std::string& context_;
  size_t pos_ = 0;
};

uint16_t LoadU16(const char* data) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(data);
  return static_cast<uint16_t>(bytes[0] | (bytes[1] << 8));
}

uint32_t LoadU32(const char* data) {
  const auto* bytes = reinterpret_cast<const unsigned char*>(data);
  return static_cast<uint32_t>(bytes[0]) |
         (static_cast<uint32_t>(bytes[1]) << 8) |
         (static_cast<uint32_t>(bytes[2]) << 16) |
         (static_cast<uint32_t>(bytes[3]) << 24);
}

uint64_t LoadU64(const char* data) {
  return static_cast<uint64_t>(LoadU32(data)) |
         (static_cast<uint64_t>(LoadU32(data + 4)) << 32);
}

void AppendU16(uint16_t value, std::string* out) {
  out->push_back(static_cast<char>(value & 0xff));
  out->push_back(static_cast<char>(value >> 8));
}

void AppendU32(uint32_t value, std::string* out) {
  for (int i = 0; i < 4; ++i)
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

// Values of a Fortran-order array (first index fastest) in C order.
std::vector<double> FortranToC(const std::vector<double>& fortran,
                               const std::vector<int64_t>& shape) {
  const int ndim = static_cast<int>(shape.size());
  std::vector<double> c(fortran.size());
  if (c.empty()) return c;
  std::vector<int64_t> fortran_stride(ndim, 1);
  for (int k = 1; k < ndim; ++k)
    fortran_stride[k] = fortran_stride[k - 1] * shape[k - 1];
  std::vector<int64_t> index(ndim, 0);
  int64_t fortran_offset = 0;
  for (size_t c_offset = 0; c_offset < c.size(); ++c_offset) {
    c[c_offset] = fortran[fortran_offset];
    for (int k = ndim - 1; k >= 0;
         --k) {  // Increment the C multi-index, last fastest.
      ++index[k];
      fortran_offset += fortran_stride[k];
      if (index[k] < shape[k]) break;
      fortran_offset -= fortran_stride[k] * shape[k];
      index[k] = 0;
    }
  }
  return c;
}

// Parses one .npy file; `context` ("pose.npy" or "smpl.npz: array 'f'")
// prefixes errors.
NpyArray ParseNpy(const char* data, size_t size, const std::string& context) {
  CHECK(HostIsLittleEndian())
      << "pina_ceres .npy I/O assumes a little-endian host";
  PINA_INPUT_CHECK(size >= kNpyMagicSize + 2 &&
                       std::memcmp(data, kNpyMagic, kNpyMagicSize) == 0,
                   context,
                   ": not a .npy array (missing \\x93NUMPY magic)");
  const int major = static_cast<unsigned char>(data[6]);
  const int minor = static_cast<unsigned char>(data[7]);
  PINA_INPUT_CHECK(major >= 1 && major <= 3,
                   context,
                   ": unsupported .npy format version ",
                   major,
                   ".",
                   minor,
                   " (supported: 1.0, 2.0, 3.0)");
  const size_t length_size = major == 1 ? 2 : 4;
  const size_t header_start = kNpyMagicSize + 2 + length_size;
  PINA_INPUT_CHECK(size >= header_start, context, ": truncated .npy header");
  const size_t header_length =
      major == 1 ? LoadU16(data + 8) : static_cast<size_t>(LoadU32(data + 8));
  PINA_INPUT_CHECK(size - header_start >= header_length,
                   context,
                   ": truncated .npy header (",
                   header_length,
                   " bytes announced, ",
                   size - header_start,
                   " present)");
  const std::string header(data + header_start, header_length);

  NpyArray array;
  bool fortran_order = false;
  NpyHeaderParser(header, context)
      .Parse(&array.dtype, &fortran_order, &array.shape);
  Dtype dtype;
  PINA_INPUT_CHECK(ParseDtype(array.dtype, &dtype),
                   context,
                   ": unsupported dtype '",
                   array.dtype,
                   "' (supported: ",
                   kSupportedDtypes,
                   ")");

  const size_t data_start = header_start + header_length;
  const uint64_t available = size - data_start;
  uint64_t count = 1;
  for (const int64_t extent : array.shape) {
    // Guard the product against overflow: it must fit in the bytes that are
    // present.
    PINA_INPUT_CHECK(
        extent == 0 || count <= available / dtype.item_size / extent,
        context,
        ": truncated .npy data: shape ",
        FormatShape(array.shape),
        " of ",
        array.dtype,
        " needs more than the ",
        available,
        " bytes present");
    count *= extent;
  }
  const uint64_t expected = count * dtype.item_size;
  PINA_INPUT_CHECK(available == expected,
                   context,
                   ": .npy data has ",
                   available,
                   " bytes but shape ",
                   FormatShape(array.shape),
                   " of ",
                   array.dtype,
                   " needs ",
                   expected);
  array.values.resize(count);
  DecodeValues(dtype,
               data + data_start,
               static_cast<int64_t>(count),
               array.values.data());
  if (fortran_order && array.shape.size() > 1) {
    array.values = FortranToC(array.values, array.shape);
  }
  return array;
}

std::string SerializeNpy(const NpyArray& array, const std::string& name) {
  Dtype dtype;
  CHECK(ParseDtype(array.dtype, &dtype))
      << name << ": cannot write dtype '" << array.dtype << "'";
  for (const int64_t extent : array.shape) CHECK_GE(extent, 0) << name;
  CHECK_EQ(static_cast<int64_t>(array.values.size()), array.size())
      << name << ": " << array.values.size() << " values for shape "
      << array.ShapeString();

  std::string header = StrCat("{'descr': '",
                              array.dtype,
                              "', 'fortran_order': False, 'shape': ",
                              FormatShape(array.shape),
                              ", }");
  // Pad with spaces and end with '\n' so the data starts 64-byte aligned, like
  // NumPy.
  const size_t prefix_size = kNpyMagicSize + 2 + 2;
  const size_t padded = (prefix_size + header.size() + 1 + 63) / 64 * 64;
  header.append(padded - prefix_size - header.size() - 1, ' ');
  header.push_back('\n');
  CHECK_LE(header.size(), 65535u) << name << ": .npy header too long";

  std::string bytes(kNpyMagic, kNpyMagicSize);
  bytes.push_back(1);  // Version 1.0.
  bytes.push_back(0);
  AppendU16(static_cast<uint16_t>(header.size()), &bytes);
  bytes += header;
  const size_t data_start = bytes.size();
  bytes.resize(data_start + array.values.size() * dtype.item_size);
  EncodeValues(dtype, array.dtype, array.values, &bytes[data_start]);
  return bytes;
}

// ---------------------------------------------------------------------------------------
// Zip container.

struct ZipEntry {
  std::string name;
  uint16_t flags = 0;
  uint16_t method = 0;
  uint32_t crc32 = 0;
  uint64_t compressed_size = 0;
  uint64_t uncompressed_size = 0;
  uint64_t local_header_offset = 0;
};

uint32_t Crc32(const char* data, uint64_t size) {
  uLong crc = crc32(0L, Z_NULL, 0);
  // zlib takes uInt lengths; feed large buffers in chunks.
  constexpr uint64_t kChunk = 1u << 30;
  for (uint64_t done = 0; done < size; done += kChunk) {
    const uInt length = static_cast<uInt>(std::min(kChunk, size - done));
    crc = crc32(crc, reinterpret_cast<const Bytef*>(data + done), length);
  }
  return static_cast<uint32_t>(crc);
}

// Fields stored as 0xFFFFFFFF in the central directory live in the zip64 extra
// field, in the order uncompressed size, compressed size, local header offset.
void ReadZip64Extra(const char* extra,
                    size_t extra_size,
                    const std::string& context,
                    ZipEntry* entry) {
  size_t pos = 0;
  while (pos + 4 <= extra_size) {
    const uint16_t id = LoadU16(extra + pos);
    const uint16_t size = LoadU16(extra + pos + 2);
    PINA_INPUT_CHECK(
        pos + 4 + size <= extra_size, context, ": malformed zip extra field");
    if (id == kZip64ExtraFieldId) {
      size_t field = pos + 4;
      const size_t end = field + size;
      for (uint64_t* value : {&entry->uncompressed_size,
                              &entry->compressed_size,
                              &entry->local_header_offset}) {
        if (*value != 0xFFFFFFFFu) continue;
        PINA_INPUT_CHECK(
            field + 8 <= end, context, ": malformed zip64 extra field");
        *value = LoadU64(extra + field);
        field += 8;
      }
      return;
    }
    pos += 4 + size;
  }
}

std::vector<ZipEntry> ReadCentralDirectory(const std::string& bytes,
                                           const std::string& path) {
  PINA_INPUT_CHECK(
      !(bytes.size() >= kNpyMagicSize &&
        bytes.compare(0, kNpyMagicSize, kNpyMagic, kNpyMagicSize) == 0),
      path,
      ": is a single .npy array, not an .npz archive");
  // The end-of-central-directory record is the last 22 bytes plus an optional
  // comment.
  PINA_INPUT_CHECK(bytes.size() >= kEndOfCentralDirectorySize,
                   path,
                   ": not an .npz (zip) file or truncated (",
                   bytes.size(),
                   " bytes)");
  size_t eocd = std::string::npos;
  const size_t last = bytes.size() - kEndOfCentralDirectorySize;
  const size_t first = last > 65535 ? last - 65535 : 0;
  for (size_t pos = last + 1; pos-- > first;) {
    if (LoadU32(&bytes[pos]) == kEndOfCentralDirectorySignature) {
      eocd = pos;
      break;
    }
  }
  PINA_INPUT_CHECK(
      eocd != std::string::npos,
      path,
      ": not an .npz (zip) file or truncated (no end of central directory)");
  const char* record = &bytes[eocd];
  const uint16_t disk = LoadU16(record + 4);
  const uint16_t central_disk = LoadU16(record + 6);
  const uint16_t entries_on_disk = LoadU16(record + 8);
  const uint16_t num_entries = LoadU16(record + 10);
  const uint32_t central_size = LoadU32(record + 12);
  const uint32_t central_offset = LoadU32(record + 16);
  const bool zip64_locator =
      eocd >= 20 &&
      LoadU32(&bytes[eocd - 20]) == kZip64EndOfCentralDirectoryLocatorSignature;
  PINA_INPUT_CHECK(
      !zip64_locator && num_entries != 0xFFFF && central_size != 0xFFFFFFFFu &&
          central_offset != 0xFFFFFFFFu,
      path,
      ": zip64 archives (over 65535 arrays or 4 GB) are not supported");
  PINA_INPUT_CHECK(
      disk == 0 && central_disk == 0 && entries_on_disk == num_entries,
      path,
      ": multi-part zip archives are not supported");
  PINA_INPUT_CHECK(static_cast<uint64_t>(central_offset) + central_size <= eocd,
                   path,
                   ": truncated or malformed zip central directory");

  std::vector<ZipEntry> entries;
  size_t pos = central_offset;
  const size_t end = static_cast<size_t>(central_offset) + central_size;
  for (int i = 0; i < num_entries; ++i) {
    PINA_INPUT_CHECK(pos + kCentralHeaderSize <= end &&
                         LoadU32(&bytes[pos]) == kCentralHeaderSignature,
                     path,
                     ": malformed zip central directory (entry ",
                     i,
                     ")");
    const char* header = &bytes[pos];
    ZipEntry entry;
    entry.flags = LoadU16(header + 8);
    entry.method = LoadU16(header + 10);
    entry.crc32 = LoadU32(header + 16);
    entry.compressed_size = LoadU32(header + 20);
    entry.uncompressed_size = LoadU32(header + 24);
    const uint16_t name_size = LoadU16(header + 28);
    const uint16_t extra_size = LoadU16(header + 30);
    const uint16_t comment_size = LoadU16(header + 32);
    entry.local_header_offset = LoadU32(header + 42);
    const size_t next =
        pos + kCentralHeaderSize + name_size + extra_size + comment_size;
    PINA_INPUT_CHECK(
        next <= end, path, ": malformed zip central directory (entry ", i, ")");
    entry.name.assign(header + kCentralHeaderSize, name_size);
    ReadZip64Extra(header + kCentralHeaderSize + name_size,
                   extra_size,
                   StrCat(path, ": entry '", entry.name, "'"),
                   &entry);
    entries.push_back(std::move(entry));
    pos = next;
  }
  return entries;
}

// The uncompressed, CRC-checked contents of one entry.
std::string ExtractEntry(const std::string& bytes,
                         const ZipEntry& entry,
                         const std::string& context) {
  PINA_INPUT_CHECK(
      entry.local_header_offset <= bytes.size() &&
          bytes.size() - entry.local_header_offset >= kLocalHeaderSize &&
          LoadU32(&bytes[entry.local_header_offset]) == kLocalHeaderSignature,
      context,
      ": truncated or malformed zip entry (bad local header)");
  PINA_INPUT_CHECK((entry.flags & 1) == 0,
                   context,
                   ": encrypted zip entries are not supported");
  const char* local = &bytes[entry.local_header_offset];
  // The local name/extra lengths may differ from the central ones (e.g. zip64
  // extras).
  const uint64_t data_start = entry.local_header_offset + kLocalHeaderSize +
                              LoadU16(local + 26) + LoadU16(local + 28);
  PINA_INPUT_CHECK(data_start <= bytes.size() &&
                       bytes.size() - data_start >= entry.compressed_size,
                   context,
                   ": truncated zip entry (",
                   entry.compressed_size,
                   " bytes announced)");
  const char* compressed = bytes.data() + data_start;

  std::string contents;
  if (entry.method == kMethodStored) {
    PINA_INPUT_CHECK(entry.compressed_size == entry.uncompressed_size,
                     context,
                     ": malformed stored zip entry (sizes differ)");
    contents.assign(compressed, entry.compressed_size);
  } else if (entry.method == kMethodDeflate) {
    contents.resize(entry.uncompressed_size);
    z_stream stream;
    std::memset(&stream, 0, sizeof(stream));
    // zlib rejects a null output pointer even when there is nothing to write.
    Bytef no_output = 0;
    stream.next_out = &no_output;
    // Negative window bits: raw deflate data, as zip stores it (no zlib
    // header).
    CHECK_EQ(inflateInit2(&stream, -15), Z_OK);
    uint64_t consumed = 0, produced = 0;
    int status = Z_OK;
    constexpr uint64_t kChunk = 1u << 30;
    while (status == Z_OK) {
      if (stream.avail_in == 0 && consumed < entry.compressed_size) {
        stream.next_in =
            reinterpret_cast<Bytef*>(const_cast<char*>(compressed + consumed));
        stream.avail_in = static_cast<uInt>(
            std::min(kChunk, entry.compressed_size - consumed));
        consumed += stream.avail_in;
      }
      if (stream.avail_out == 0 && produced < entry.uncompressed_size) {
        stream.next_out = reinterpret_cast<Bytef*>(&contents[produced]);
        stream.avail_out = static_cast<uInt>(
            std::min(kChunk, entry.uncompressed_size - produced));
        produced += stream.avail_out;
      }
      const uInt in_before = stream.avail_in, out_before = stream.avail_out;
      status = inflate(&stream, Z_NO_FLUSH);
      if (status == Z_BUF_ERROR ||
          (status == Z_OK && stream.avail_in == in_before &&
           stream.avail_out == out_before)) {
        break;  // No progress possible: input exhausted or output full.
      }
    }
    const uint64_t total_out = produced - stream.avail_out;
    inflateEnd(&stream);
    PINA_INPUT_CHECK(
        status == Z_STREAM_END && total_out == entry.uncompressed_size,
        context,
        ": corrupt or truncated deflate data");
  } else {
    throw InputError(StrCat(context,
                            ": zip compression method ",
                            entry.method,
                            " is not supported (only stored and deflate)"));
  }
  PINA_INPUT_CHECK(Crc32(contents.data(), contents.size()) == entry.crc32,
                   context,
                   ": CRC-32 mismatch (corrupt file)");
  return contents;
}

bool EndsWith(const std::string& text, const std::string& suffix) {
  return text.size() >= suffix.size() &&
         text.compare(text.size() - suffix.size(), suffix.size(), suffix) == 0;
}

// `names` null: every .npy entry.
NpzArchive ReadNpzImpl(const std::string& path,
                       const std::vector<std::string>* names) {
  RequireFile(path, "npz file");
  const std::string bytes = ReadFileToString(path);
  const std::vector<ZipEntry> entries = ReadCentralDirectory(bytes, path);
  std::set<std::string> wanted;
  if (names != nullptr) wanted.insert(names->begin(), names->end());
  NpzArchive arrays;
  for (const ZipEntry& entry : entries) {
    if (!EndsWith(entry.name, ".npy")) continue;  // np.load ignores these too.
    const std::string name = entry.name.substr(0, entry.name.size() - 4);
    if (names != nullptr && wanted.count(name) == 0) continue;
    const std::string context = StrCat(path, ": array '", name, "'");
    PINA_INPUT_CHECK(
        arrays.count(name) == 0, context, ": stored twice in the archive");
    const std::string contents = ExtractEntry(bytes, entry, context);
    arrays[name] = ParseNpy(contents.data(), contents.size(), context);
  }
  return arrays;
}

void WriteBytes(const std::string& path, const std::string& bytes) {
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream stream(temp_path, std::ios::binary | std::ios::trunc);
    PINA_INPUT_CHECK(
        stream.good(), "cannot open '", temp_path, "' for writing");
    stream.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
    stream.close();
    PINA_INPUT_CHECK(stream.good(), "cannot write '", path, "'");
  });
}

}  // namespace

int64_t NpyArray::size() const {
  int64_t count = 1;
  for (const int64_t extent : shape) count *= extent;
  return count;
}

std::string NpyArray::ShapeString() const { return FormatShape(shape); }

NpzArchive ReadNpz(const std::string& path) {
  return ReadNpzImpl(path, nullptr);
}

NpzArchive ReadNpz(const std::string& path,
                   const std::vector<std::string>& names) {
  return ReadNpzImpl(path, &names);
}

void WriteNpz(const std::string& path, const NpzArchive& arrays) {
  // Fixed timestamp (1980-01-01 00:00, the DOS epoch) keeps outputs
  // reproducible.
  constexpr uint16_t kDosTime = 0;
  constexpr uint16_t kDosDate = (1 << 5) | 1;
  constexpr uint16_t kVersion = 20;
  std::string bytes, central;
  for (const auto& [name, array] : arrays) {
    CHECK(!name.empty()) << "empty array name";
    const std::string entry_name = name + ".npy";
    CHECK_LE(entry_name.size(), 65535u);
    const std::string npy = SerializeNpy(array, name);
    const uint64_t offset = bytes.size();
    PINA_INPUT_CHECK(
        npy.size() < 0xFFFFFFFFu && offset + npy.size() < 0xFFFFFFFFu,
        path,
        ": arrays too large for a .npz without zip64 (4 GB)");
    const uint32_t crc = Crc32(npy.data(), npy.size());
    const auto size = static_cast<uint32_t>(npy.size());

    AppendU32(kLocalHeaderSignature, &bytes);
    AppendU16(kVersion, &bytes);  // Version needed to extract.
    AppendU16(0, &bytes);         // Flags.
    AppendU16(kMethodStored, &bytes);
    AppendU16(kDosTime, &bytes);
    AppendU16(kDosDate, &bytes);
    AppendU32(crc, &bytes);
    AppendU32(size, &bytes);  // Compressed size.
    AppendU32(size, &bytes);  // Uncompressed size.
    AppendU16(static_cast<uint16_t>(entry_name.size()), &bytes);
    AppendU16(0, &bytes);  // Extra field length.
    bytes += entry_name;
    bytes += npy;

    AppendU32(kCentralHeaderSignature, &central);
    AppendU16(kVersion, &central);  // Version made by (MS-DOS, 2.0).
    AppendU16(kVersion, &central);  // Version needed to extract.
    AppendU16(0, &central);
    AppendU16(kMethodStored, &central);
    AppendU16(kDosTime, &central);
    AppendU16(kDosDate, &central);
    AppendU32(crc, &central);
    AppendU32(size, &central);
    AppendU32(size, &central);
    AppendU16(static_cast<uint16_t>(entry_name.size()), &central);
    AppendU16(0, &central);  // Extra field length.
    AppendU16(0, &central);  // Comment length.
    AppendU16(0, &central);  // Disk number.
    AppendU16(0, &central);  // Internal attributes.
    AppendU32(0, &central);  // External attributes.
    AppendU32(static_cast<uint32_t>(offset), &central);
    central += entry_name;
  }
  PINA_INPUT_CHECK(arrays.size() < 0xFFFF,
                   path,
                   ": too many arrays for a .npz without zip64");
  PINA_INPUT_CHECK(bytes.size() + central.size() < 0xFFFFFFFFu,
                   path,
                   ": arrays too large for a .npz without zip64 (4 GB)");
  const auto central_offset = static_cast<uint32_t>(bytes.size());
  bytes += central;
  AppendU32(kEndOfCentralDirectorySignature, &bytes);
  AppendU16(0, &bytes);  // This disk.
  AppendU16(0, &bytes);  // Disk with the central directory.
  AppendU16(static_cast<uint16_t>(arrays.size()), &bytes);
  AppendU16(static_cast<uint16_t>(arrays.size()), &bytes);
  AppendU32(static_cast<uint32_t>(central.size()), &bytes);
  AppendU32(central_offset, &bytes);
  AppendU16(0, &bytes);  // Comment length.
  WriteBytes(path, bytes);
}

NpyArray ReadNpy(const std::string& path) {
  RequireFile(path, "npy file");
  const std::string bytes = ReadFileToString(path);
  return ParseNpy(bytes.data(), bytes.size(), path);
}

void WriteNpy(const std::string& path, const NpyArray& array) {
  WriteBytes(path, SerializeNpy(array, path));
}

const NpyArray& RequireArray(const NpzArchive& arrays,
                             const std::string& path,
                             const std::string& name,
                             const std::vector<int64_t>& expected_shape,
                             const std::string& expected_description) {
  const auto it = arrays.find(name);
  PINA_INPUT_CHECK(it != arrays.end(),
                   path,
                   ": missing array '",
                   name,
                   "' (expected shape ",
                   expected_description,
                   ")");
  const NpyArray& array = it->second;
  bool matches = array.shape.size() == expected_shape.size();
  for (size_t i = 0; matches && i < expected_shape.size(); ++i) {
    matches = expected_shape[i] == -1 || expected_shape[i] == array.shape[i];
  }
  PINA_INPUT_CHECK(matches,
                   path,
                   ": array '",
                   name,
                   "' has shape ",
                   array.ShapeString(),
                   " but expected ",
                   expected_description,
                   " = ",
                   FormatShape(expected_shape));
  return array;
}

void RequireFiniteValues(const NpyArray& array,
                         const std::string& path,
                         const std::string& name) {
  for (int64_t i = 0; i < array.size(); ++i) {
    PINA_INPUT_CHECK(std::isfinite(array.values[i]),
                     path,
                     ": array '",
                     name,
                     "' has a non-finite value (",
                     array.values[i],
                     ") at flat index ",
                     i);
  }
}

}  // namespace pina
