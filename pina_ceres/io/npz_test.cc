// Tests of .npy/.npz reading and writing: round trips, hand-built Fortran-order
// and deflated archives, malformed and truncated files, and interoperability
// with Python.
#include "pina_ceres/io/npz.h"

#include <dlfcn.h>
#include <gtest/gtest.h>
#include <zlib.h>

#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// zlib is a private dependency of pina_io, so the test does not link it; it
// takes the functions from the copy already loaded with libpina_io instead.
template <typename Function>
Function* Zlib(Function* /*declaration*/, const char* name) {
  void* symbol = dlsym(RTLD_DEFAULT, name);
  EXPECT_NE(symbol, nullptr) << name;
  return reinterpret_cast<Function*>(symbol);
}

uint32_t TestCrc32(const std::string& data) {
  return static_cast<uint32_t>(
      Zlib(&crc32, "crc32")(0,
                            reinterpret_cast<const Bytef*>(data.data()),
                            static_cast<uInt>(data.size())));
}

void WriteString(const std::string& path, const std::string& bytes) {
  std::ofstream stream(path, std::ios::binary | std::ios::trunc);
  stream.write(bytes.data(), static_cast<std::streamsize>(bytes.size()));
  ASSERT_TRUE(stream.good());
}

void PutU16(uint16_t value, std::string* out) {
  out->push_back(static_cast<char>(value & 0xff));
  out->push_back(static_cast<char>(value >> 8));
}

void PutU32(uint32_t value, std::string* out) {
  for (int i = 0; i < 4; ++i)
    out->push_back(static_cast<char>((value >> (8 * i)) & 0xff));
}

// A .npy file built byte by byte (independent of the writer under test).
std::string MakeNpy(const std::string& dict,
                    const std::string& data,
                    int major = 1) {
  std::string header = dict;
  const size_t prefix = major == 1 ? 10 : 12;
  while ((prefix + header.size() + 1) % 64 != 0) header.push_back(' ');
  header.push_back('\n');
  std::string bytes = "\x93NUMPY";
  bytes.push_back(static_cast<char>(major));
  bytes.push_back(0);
  if (major == 1) {
    PutU16(static_cast<uint16_t>(header.size()), &bytes);
  } else {
    PutU32(static_cast<uint32_t>(header.size()), &bytes);
  }
  return bytes + header + data;
}

template <typename T>
std::string RawBytes(const std::vector<T>& values) {
  return std::string(reinterpret_cast<const char*>(values.data()),
                     values.size() * sizeof(T));
}

std::string RawDeflate(const std::string& input) {
  z_stream stream;
  std::memset(&stream, 0, sizeof(stream));
  EXPECT_EQ(
      Zlib(&deflateInit2_, "deflateInit2_")(&stream,
                                            9,
                                            Z_DEFLATED,
                                            -15,
                                            8,
                                            Z_DEFAULT_STRATEGY,
                                            ZLIB_VERSION,
                                            static_cast<int>(sizeof(z_stream))),
      Z_OK);
  std::string output(Zlib(&deflateBound, "deflateBound")(&stream, input.size()),
                     '\0');
  stream.next_in = reinterpret_cast<Bytef*>(const_cast<char*>(input.data()));
  stream.avail_in = static_cast<uInt>(input.size());
  stream.next_out = reinterpret_cast<Bytef*>(&output[0]);
  stream.avail_out = static_cast<uInt>(output.size());
  EXPECT_EQ(Zlib(&deflate, "deflate")(&stream, Z_FINISH), Z_STREAM_END);
  output.resize(stream.total_out);
  Zlib(&deflateEnd, "deflateEnd")(&stream);
  return output;
}

struct TestEntry {
  std::string name;      // With ".npy".
  std::string contents;  // Uncompressed.
  bool deflate = false;
  size_t drop_tail = 0;  // Bytes cut from the end of the stored data.
};

// A zip archive built by hand, the way Python's zipfile lays it out.
std::string MakeZip(const std::vector<TestEntry>& entries) {
  std::string bytes, central;
  for (const TestEntry& entry : entries) {
    std::string stored =
        entry.deflate ? RawDeflate(entry.contents) : entry.contents;
    stored.resize(stored.size() - entry.drop_tail);
    const uint32_t crc = TestCrc32(entry.contents);
    const uint16_t method = entry.deflate ? 8 : 0;
    const uint32_t offset = static_cast<uint32_t>(bytes.size());
    PutU32(0x04034b50, &bytes);
    PutU16(20, &bytes);
    PutU16(0, &bytes);
    PutU16(method, &bytes);
    PutU32(0, &bytes);  // Time and date.
    PutU32(crc, &bytes);
    PutU32(static_cast<uint32_t>(stored.size()), &bytes);
    PutU32(static_cast<uint32_t>(entry.contents.size()), &bytes);
    PutU16(static_cast<uint16_t>(entry.name.size()), &bytes);
    PutU16(0, &bytes);
    bytes += entry.name + stored;

    PutU32(0x02014b50, &central);
    PutU16(20, &central);
    PutU16(20, &central);
    PutU16(0, &central);
    PutU16(method, &central);
    PutU32(0, &central);
    PutU32(crc, &central);
    PutU32(static_cast<uint32_t>(stored.size()), &central);
    PutU32(static_cast<uint32_t>(entry.contents.size()), &central);
    PutU16(static_cast<uint16_t>(entry.name.size()), &central);
    PutU32(0, &central);  // Extra and comment lengths.
    PutU32(0, &central);  // Disk number and internal attributes.
    PutU32(0, &central);  // External attributes.
    PutU32(offset, &central);
    central += entry.name;
  }
  const uint32_t central_offset = static_cast<uint32_t>(bytes.size());
  bytes += central;
  PutU32(0x06054b50, &bytes);
  PutU32(0, &bytes);
  PutU16(static_cast<uint16_t>(entries.size()), &bytes);
  PutU16(static_cast<uint16_t>(entries.size()), &bytes);
  PutU32(static_cast<uint32_t>(central.size()), &bytes);
  PutU32(central_offset, &bytes);
  PutU16(0, &bytes);
  return bytes;
}

NpzArchive MakeMixedArchive() {
  NpzArchive arrays;
  NpyArray& a = arrays["doubles"];
  a.dtype = "<f8";
  a.shape = {2, 3, 4};
  for (int i = 0; i < 24; ++i)
    a.values.push_back(0.1 * i - 1.0 / 3.0 + 1e300 * (i == 5));
  NpyArray& b = arrays["floats"];
  b.dtype = "<f4";
  b.shape = {5};
  b.values = {0.5, -2.25, 1e-3, 3.0e10, 0.0};
  const std::vector<std::pair<std::string, std::vector<double>>> ints = {
      {"<i1", {-128, 127, 0}},
      {"<i2", {-32768, 32767, 1}},
      {"<i4", {-2147483648.0, 2147483647.0, -1}},
      {"<i8", {-1, 9007199254740992.0, -9007199254740992.0}},
      {"|u1", {0, 255, 7}},
      {"<u2", {0, 65535, 9}},
      {"<u4", {0, 4294967295.0, 3}},
      {"<u8", {0, 18446744073709549568.0, 11}},
      {"|b1", {1, 0, 1}},
      {"|i1", {-5, 5, 0}}};
  for (size_t i = 0; i < ints.size(); ++i) {
    NpyArray& c = arrays["int" + std::to_string(i)];
    c.dtype = ints[i].first;
    c.shape = {1, 3};
    c.values = ints[i].second;
  }
  NpyArray& scalar = arrays["scalar"];
  scalar.shape = {};
  scalar.values = {42.0};
  NpyArray& empty = arrays["empty"];
  empty.shape = {0, 3};
  return arrays;
}

TEST(Npz, RoundTripOfDtypesAndShapes) {
  const std::string path = JoinPath(MakeTestDir(), "mixed.npz");
  const NpzArchive written = MakeMixedArchive();
  WriteNpz(path, written);
  const NpzArchive read = ReadNpz(path);
  ASSERT_EQ(read.size(), written.size());
  for (const auto& [name, array] : written) {
    SCOPED_TRACE(name);
    ASSERT_EQ(read.count(name), 1u);
    const NpyArray& back = read.at(name);
    EXPECT_EQ(back.dtype, array.dtype);
    EXPECT_EQ(back.shape, array.shape);
    ASSERT_EQ(back.values.size(), array.values.size());
    for (size_t i = 0; i < array.values.size(); ++i) {
      const double expected =
          array.dtype == "<f4"
              ? static_cast<double>(static_cast<float>(array.values[i]))
              : array.values[i];
      EXPECT_EQ(back.values[i], expected) << "index " << i;  // Bit-exact.
    }
  }
  EXPECT_EQ(read.at("scalar").size(), 1);
  EXPECT_EQ(read.at("empty").size(), 0);
  EXPECT_EQ(read.at("doubles").ShapeString(), "(2, 3, 4)");
  EXPECT_EQ(read.at("floats").ShapeString(), "(5,)");

  // Selective reading returns only the requested arrays (absent names are
  // ignored).
  const NpzArchive some = ReadNpz(path, {"floats", "int3", "not_there"});
  ASSERT_EQ(some.size(), 2u);
  EXPECT_EQ(some.at("int3").values, written.at("int3").values);
}

TEST(Npz, WrittenHeaderIsNumPyCompatible) {
  const std::string path = JoinPath(MakeTestDir(), "one.npy");
  NpyArray array;
  array.shape = {2, 3};
  array.values = {1, 2, 3, 4, 5, 6};
  WriteNpy(path, array);
  const std::string bytes = ReadFileToString(path);
  ASSERT_GT(bytes.size(), 10u);
  EXPECT_EQ(bytes.substr(0, 8), std::string("\x93NUMPY\x01\x00", 8));
  const size_t header_length = static_cast<unsigned char>(bytes[8]) |
                               (static_cast<unsigned char>(bytes[9]) << 8);
  EXPECT_EQ((10 + header_length) % 64, 0u);  // Data aligned as NumPy does.
  EXPECT_EQ(bytes[10 + header_length - 1], '\n');
  const std::string dict =
      "{'descr': '<f8', 'fortran_order': False, 'shape': (2, 3), }";
  EXPECT_EQ(bytes.substr(10, dict.size()), dict);
  EXPECT_EQ(bytes.size(), 10 + header_length + 6 * 8);
  EXPECT_EQ(ReadNpy(path).values, array.values);
}

TEST(Npz, FortranOrderIsReturnedInCOrder) {
  // a[i, j, k] = 100 i + 10 j + k of shape (2, 3, 4), stored first index
  // fastest.
  std::vector<double> fortran;
  for (int k = 0; k < 4; ++k) {
    for (int j = 0; j < 3; ++j) {
      for (int i = 0; i < 2; ++i) fortran.push_back(100 * i + 10 * j + k);
    }
  }
  const std::string npy =
      MakeNpy("{'descr': '<f8', 'fortran_order': True, 'shape': (2, 3, 4), }",
              RawBytes(fortran));
  // A float32 Fortran matrix in a version 2.0 file with double-quoted keys.
  const std::vector<float> matrix = {
      1, 4, 2, 5, 3, 6};  // [[1, 2, 3], [4, 5, 6]].
  const std::string npy2 = MakeNpy(
      "{\"descr\": \"<f4\", \"fortran_order\": True, \"shape\": (2, 3)}",
      RawBytes(matrix),
      2);
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "fortran.npz");
  WriteString(path, MakeZip({{"cube.npy", npy}, {"matrix.npy", npy2}}));

  const NpzArchive arrays = ReadNpz(path);
  const NpyArray& cube = arrays.at("cube");
  ASSERT_EQ(cube.shape, (std::vector<int64_t>{2, 3, 4}));
  int c = 0;
  for (int i = 0; i < 2; ++i) {
    for (int j = 0; j < 3; ++j) {
      for (int k = 0; k < 4; ++k)
        EXPECT_EQ(cube.values[c++], 100 * i + 10 * j + k);
    }
  }
  EXPECT_EQ(arrays.at("matrix").values,
            (std::vector<double>{1, 2, 3, 4, 5, 6}));
  EXPECT_EQ(arrays.at("matrix").dtype, "<f4");

  WriteString(JoinPath(dir, "cube.npy"), npy);
  EXPECT_EQ(ReadNpy(JoinPath(dir, "cube.npy")).values, cube.values);
}

TEST(Npz, DeflatedEntriesAreInflatedAndChecked) {
  std::vector<int32_t> values(5000);
  for (int i = 0; i < 5000; ++i) values[i] = (i % 17) - 8;
  const std::string npy =
      MakeNpy("{'descr': '<i4', 'fortran_order': False, 'shape': (1000, 5), }",
              RawBytes(values));
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "compressed.npz");
  const std::string zip =
      MakeZip({{"ints.npy", npy, true}, {"notes.txt", "ignored"}});
  ASSERT_LT(zip.size(), npy.size() / 4);  // Really compressed.
  WriteString(path, zip);
  const NpzArchive arrays = ReadNpz(path);
  ASSERT_EQ(arrays.size(),
            1u);  // Non-.npy entries are skipped, as np.load does.
  const NpyArray& ints = arrays.at("ints");
  ASSERT_EQ(ints.shape, (std::vector<int64_t>{1000, 5}));
  for (int i = 0; i < 5000; ++i) ASSERT_EQ(ints.values[i], values[i]);

  // Flip one bit inside the compressed stream: inflate or the CRC check must
  // notice.
  std::string corrupt = zip;
  corrupt[30 + 8 + RawDeflate(npy).size() / 2] ^= 0x10;
  WriteString(path, corrupt);
  const std::string message = InputErrorMessage([&] { ReadNpz(path); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("'ints'"), std::string::npos) << message;
}

TEST(Npz, CorruptStoredDataFailsTheCrcCheck) {
  const std::string path = JoinPath(MakeTestDir(), "crc.npz");
  NpzArchive arrays;
  arrays["x"].shape = {4};
  arrays["x"].values = {1, 2, 3, 4};
  WriteNpz(path, arrays);
  std::string bytes = ReadFileToString(path);
  bytes[30 + 5 + 64 + 3] ^= 1;  // Inside the first value.
  WriteString(path, bytes);
  const std::string message = InputErrorMessage([&] { ReadNpz(path); });
  EXPECT_NE(message.find("CRC"), std::string::npos) << message;
  EXPECT_NE(message.find("'x'"), std::string::npos) << message;
}

TEST(Npz, EveryTruncationIsAnInputError) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "full.npz");
  NpzArchive arrays;
  arrays["a"].shape = {3, 2};
  arrays["a"].values = {1, 2, 3, 4, 5, 6};
  arrays["b"].dtype = "<i8";
  arrays["b"].shape = {2};
  arrays["b"].values = {-1, 7};
  WriteNpz(path, arrays);
  const std::string bytes = ReadFileToString(path);
  const std::string truncated = JoinPath(dir, "truncated.npz");
  for (size_t length = 0; length < bytes.size(); ++length) {
    WriteString(truncated, bytes.substr(0, length));
    const std::string message = InputErrorMessage([&] { ReadNpz(truncated); });
    EXPECT_NE(message.find(truncated), std::string::npos)
        << length << ": " << message;
  }
  // A deflated entry whose compressed data is cut short (sizes still
  // consistent).
  const std::string npy =
      MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': (64,), }",
              RawBytes(std::vector<double>(64, 2.5)));
  WriteString(truncated, MakeZip({{"c.npy", npy, true, 4}}));
  const std::string message = InputErrorMessage([&] { ReadNpz(truncated); });
  EXPECT_NE(message.find(truncated + ": array 'c'"), std::string::npos)
      << message;
  EXPECT_NE(message.find("deflate"), std::string::npos) << message;
}

TEST(Npz, MalformedArraysNameFileAndArray) {
  const std::string dir = MakeTestDir();
  const std::string path = JoinPath(dir, "bad.npz");
  const std::string data = RawBytes(std::vector<double>{1, 2});
  const std::vector<std::pair<std::string, std::string>> cases = {
      {MakeNpy("{'descr': '>f8', 'fortran_order': False, 'shape': (2,), }",
               data),
       "unsupported dtype '>f8'"},
      {MakeNpy("{'descr': '<U3', 'fortran_order': False, 'shape': (1,), }",
               "abcabcabcabc"),
       "unsupported dtype '<U3'"},
      {MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': (3,), }",
               data),
       "truncated .npy data"},
      {MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': (1,), }",
               data),
       "has 16 bytes but shape (1,) of <f8 needs 8"},
      {MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': "
               "(99999999999999,), }",
               data),
       "truncated"},
      {MakeNpy("{'descr': '<f8', 'fortran_order': Maybe, 'shape': (2,), }",
               data),
       "malformed .npy header"},
      {MakeNpy("{'descr': '<f8', 'shape': (2,), }", data), "missing"},
      {MakeNpy(
           "{'descr': [('x', '<f8')], 'fortran_order': False, 'shape': (1,), }",
           data),
       "structured"},
      {"not an npy file at all", "magic"},
      {MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': (2,), }",
               data,
               7),
       "version 7.0"}};
  for (const auto& [npy, expected] : cases) {
    WriteString(path,
                MakeZip({{"good.npy",
                          MakeNpy("{'descr': '<f8', 'fortran_order': "
                                  "False, 'shape': (2,), }",
                                  data)},
                         {"broken.npy", npy}}));
    const std::string message = InputErrorMessage([&] { ReadNpz(path); });
    EXPECT_NE(message.find(path + ": array 'broken'"), std::string::npos)
        << message;
    EXPECT_NE(message.find(expected), std::string::npos) << message;
    // Not asking for the broken array reads the rest.
    EXPECT_EQ(ReadNpz(path, {"good"}).at("good").values,
              (std::vector<double>{1, 2}));
  }
}

TEST(Npz, MissingFileAndNonZipFiles) {
  const std::string dir = MakeTestDir();
  const std::string missing = JoinPath(dir, "missing.npz");
  EXPECT_NE(InputErrorMessage([&] { ReadNpz(missing); }).find(missing),
            std::string::npos);
  EXPECT_NE(InputErrorMessage([&] { ReadNpy(missing); }).find(missing),
            std::string::npos);

  const std::string npy_path = JoinPath(dir, "single.npz");
  WriteString(
      npy_path,
      MakeNpy("{'descr': '<f8', 'fortran_order': False, 'shape': (0,), }", ""));
  EXPECT_NE(InputErrorMessage([&] { ReadNpz(npy_path); }).find("single .npy"),
            std::string::npos);

  // An archive announcing 0xFFFF entries (zip64 marker) gets a clear message.
  std::string zip = MakeZip({});
  zip[10] = zip[11] = static_cast<char>(0xff);
  zip[8] = zip[9] = static_cast<char>(0xff);
  const std::string zip64 = JoinPath(dir, "zip64.npz");
  WriteString(zip64, zip);
  EXPECT_NE(InputErrorMessage([&] { ReadNpz(zip64); }).find("zip64"),
            std::string::npos);
}

TEST(Npz, RequireArrayChecksShapes) {
  NpzArchive arrays;
  arrays["shapedirs"].shape = {6890, 3};
  arrays["shapedirs"].values.resize(6890 * 3);
  const std::string shape_message = InputErrorMessage([&] {
    RequireArray(arrays, "smpl.npz", "shapedirs", {6890, 3, -1}, "(V, 3, B)");
  });
  EXPECT_EQ(shape_message,
            "smpl.npz: array 'shapedirs' has shape (6890, 3) but expected (V, "
            "3, B) = "
            "(6890, 3, -1)");
  const std::string missing_message = InputErrorMessage([&] {
    RequireArray(arrays, "smpl.npz", "f", {-1, 3}, "(F, 3)");
  });
  EXPECT_NE(missing_message.find("smpl.npz: missing array 'f'"),
            std::string::npos);
  EXPECT_NE(missing_message.find("(F, 3)"), std::string::npos);
  EXPECT_EQ(&RequireArray(arrays, "smpl.npz", "shapedirs", {-1, 3}, "(V, 3)"),
            &arrays.at("shapedirs"));
  EXPECT_THROW(
      RequireArray(arrays, "smpl.npz", "shapedirs", {6891, 3}, "(V, 3)"),
      InputError);
}

bool Python3Has(const std::string& module) {
  return std::system(
             ("python3 -c 'import " + module + "' >/dev/null 2>&1").c_str()) ==
         0;
}

// Python's standard zipfile module (no NumPy needed) accepts our archives and
// its deflated archives are readable by us.
TEST(Npz, InteropWithPythonZipfile) {
  if (!Python3Has("zipfile")) GTEST_SKIP() << "python3 not available";
  const std::string dir = MakeTestDir();
  const std::string ours = JoinPath(dir, "ours.npz");
  WriteNpz(ours, MakeMixedArchive());
  const std::string theirs = JoinPath(dir, "theirs.npz");
  const std::string script = JoinPath(dir, "check.py");
  WriteString(
      script,
      "import sys, zipfile\n"
      "z = zipfile.ZipFile(sys.argv[1])\n"
      "assert z.testzip() is None\n"
      "names = sorted(z.namelist())\n"
      "assert 'doubles.npy' in names and len(names) == 14, names\n"
      "with zipfile.ZipFile(sys.argv[2], 'w', zipfile.ZIP_DEFLATED) as out:\n"
      "  for n in names:\n"
      "    out.writestr(n, z.read(n))\n");
  ASSERT_EQ(
      std::system(("python3 " + script + " " + ours + " " + theirs).c_str()),
      0);
  const NpzArchive a = ReadNpz(ours);
  const NpzArchive b = ReadNpz(theirs);
  ASSERT_EQ(a.size(), b.size());
  for (const auto& [name, array] : a) {
    EXPECT_EQ(b.at(name).values, array.values) << name;
    EXPECT_EQ(b.at(name).shape, array.shape) << name;
  }
}

TEST(Npz, InteropWithNumPy) {
  if (!Python3Has("numpy")) GTEST_SKIP() << "python3 with numpy not available";
  const std::string dir = MakeTestDir();
  const std::string ours = JoinPath(dir, "ours.npz");
  WriteNpz(ours, MakeMixedArchive());
  const std::string theirs = JoinPath(dir, "theirs.npz");
  const std::string script = JoinPath(dir, "check.py");
  WriteString(
      script,
      "import sys, numpy as np\n"
      "a = np.load(sys.argv[1])\n"
      "assert a['doubles'].shape == (2, 3, 4) and a['doubles'].dtype == "
      "np.float64\n"
      "assert a['int6'].dtype == np.uint32 and a['int6'][0, 1] == 4294967295\n"
      "assert a['floats'][1] == np.float32(-2.25)\n"
      "x = np.arange(24, dtype=np.float32).reshape(2, 3, 4)\n"
      "np.savez_compressed(sys.argv[2], c=x, f=np.asfortranarray(x),\n"
      "                    i=np.array([[-1, 2]], dtype=np.int64))\n");
  ASSERT_EQ(
      std::system(("python3 " + script + " " + ours + " " + theirs).c_str()),
      0);
  const NpzArchive arrays = ReadNpz(theirs);
  for (const char* name : {"c", "f"}) {
    const NpyArray& array = arrays.at(name);
    EXPECT_EQ(array.shape, (std::vector<int64_t>{2, 3, 4}));
    for (int i = 0; i < 24; ++i) EXPECT_EQ(array.values[i], i) << name;
  }
  EXPECT_EQ(arrays.at("i").values, (std::vector<double>{-1, 2}));
}

}  // namespace
}  // namespace pina
