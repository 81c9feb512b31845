#include "pina_ceres/io/image_io.h"

#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <string>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

TEST(ImageIo, DepthRoundTripKeepsAllSixteenBits) {
  const std::string path = JoinPath(MakeTestDir(), "depth.png");
  Image<uint16_t> depth(7, 5);
  for (int y = 0; y < depth.height; ++y) {
    for (int x = 0; x < depth.width; ++x) {
      depth.at(x, y) =
          static_cast<uint16_t>(1000 * y + 37 * x + (x == 6 ? 60000 : 0));
    }
  }
  WriteDepthPng(path, depth);
  const Image<uint16_t> read = ReadDepthPng(path);
  EXPECT_EQ(read.width, 7);
  EXPECT_EQ(read.height, 5);
  EXPECT_EQ(read.channels, 1);
  EXPECT_EQ(read.pixels, depth.pixels);
  // No temporary file is left beside the output.
  int files = 0;
  for (const auto& entry :
       std::filesystem::directory_iterator(ParentPath(path))) {
    (void)entry;
    ++files;
  }
  EXPECT_EQ(files, 1);
}

TEST(ImageIo, ColorAndMaskRoundTrip) {
  const std::string dir = MakeTestDir();
  Image<uint8_t> color(4, 3, 3);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 4; ++x) {
      color.at(x, y, 0) = static_cast<uint8_t>(10 * x);
      color.at(x, y, 1) = static_cast<uint8_t>(50 * y);
      color.at(x, y, 2) = 200;
    }
  }
  WritePng(JoinPath(dir, "color.png"), color);
  const Image<uint8_t> color_read = ReadColorImage(JoinPath(dir, "color.png"));
  EXPECT_EQ(color_read.channels, 3);
  EXPECT_EQ(color_read.pixels, color.pixels);  // RGB order preserved.

  // A colour mask whose only foreground pixel is a dark blue label still
  // counts.
  Image<uint8_t> color_mask(4, 3, 3);
  color_mask.at(2, 1, 2) = 1;
  WritePng(JoinPath(dir, "color_mask.png"), color_mask);
  const Image<uint8_t> mask = ReadMaskPng(JoinPath(dir, "color_mask.png"));
  EXPECT_EQ(mask.channels, 1);
  for (int y = 0; y < 3; ++y) {
    for (int x = 0; x < 4; ++x) {
      EXPECT_EQ(mask.at(x, y) != 0, x == 2 && y == 1) << x << " " << y;
    }
  }
}

TEST(ImageIo, EightBitDepthIsRejectedWithFileAndType) {
  const std::string path = JoinPath(MakeTestDir(), "000003.png");
  WritePng(path, Image<uint8_t>(8, 8, 3));
  const std::string message = InputErrorMessage([&] { ReadDepthPng(path); });
  EXPECT_NE(message.find(path), std::string::npos) << message;
  EXPECT_NE(message.find("expected a 16-bit single-channel depth PNG"),
            std::string::npos)
      << message;
  EXPECT_NE(message.find("got 8-bit 3-channel"), std::string::npos) << message;
}

TEST(ImageIo, MissingAndCorruptFilesAreRejected) {
  const std::string dir = MakeTestDir();
  const std::string missing = JoinPath(dir, "missing.png");
  EXPECT_NE(InputErrorMessage([&] { ReadDepthPng(missing); }).find(missing),
            std::string::npos);
  EXPECT_NE(InputErrorMessage([&] { ReadMaskPng(missing); }).find(missing),
            std::string::npos);
  EXPECT_NE(InputErrorMessage([&] { ReadColorImage(missing); }).find(missing),
            std::string::npos);

  const std::string corrupt = JoinPath(dir, "corrupt.png");
  std::ofstream(corrupt) << "not a png";
  EXPECT_NE(InputErrorMessage([&] { ReadDepthPng(corrupt); }).find(corrupt),
            std::string::npos);
}

}  // namespace
}  // namespace pina
