// PNG input/output through OpenCV. Reads check the pixel type against what the
// caller expects and name the file in every error; writes encode in memory
// (cv::imencode) and go through WriteFileAtomically, so the temporary name
// needs no image extension.
#include "pina_ceres/io/image_io.h"

#include <glog/logging.h>

#include <algorithm>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

// "8-bit 3-channel", "16-bit 1-channel", "32-bit float 1-channel".
std::string DescribePixelType(const cv::Mat& image) {
  std::string depth;
  switch (image.depth()) {
    case CV_8U:
      depth = "8-bit";
      break;
    case CV_8S:
      depth = "8-bit signed";
      break;
    case CV_16U:
      depth = "16-bit";
      break;
    case CV_16S:
      depth = "16-bit signed";
      break;
    case CV_32S:
      depth = "32-bit integer";
      break;
    case CV_32F:
      depth = "32-bit float";
      break;
    case CV_64F:
      depth = "64-bit float";
      break;
    default:
      depth = "unknown-depth";
  }
  return StrCat(depth, " ", image.channels(), "-channel");
}

cv::Mat ReadUnchanged(const std::string& path, const std::string& what) {
  RequireFile(path, what);
  cv::Mat image = cv::imread(path, cv::IMREAD_UNCHANGED | cv::IMREAD_ANYDEPTH);
  PINA_INPUT_CHECK(!image.empty(),
                   path,
                   ": cannot decode the ",
                   what,
                   " (not a PNG/JPEG image or truncated)");
  return image;
}

void WriteEncoded(const std::string& path, const cv::Mat& image) {
  std::vector<uchar> bytes;
  PINA_INPUT_CHECK(
      cv::imencode(".png", image, bytes), "cannot encode '", path, "' as PNG");
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream stream(temp_path, std::ios::binary);
    PINA_INPUT_CHECK(
        stream.good(), "cannot open '", temp_path, "' for writing");
    stream.write(reinterpret_cast<const char*>(bytes.data()),
                 static_cast<std::streamsize>(bytes.size()));
    stream.close();
    PINA_INPUT_CHECK(!stream.fail(), "cannot write '", temp_path, "'");
  });
}

template <typename T>
void CheckImageSize(const Image<T>& image) {
  CHECK_GT(image.width, 0);
  CHECK_GT(image.height, 0);
  CHECK_EQ(image.pixels.size(),
           static_cast<size_t>(image.width) * image.height * image.channels);
}

}  // namespace

Image<uint16_t> ReadDepthPng(const std::string& path) {
  const cv::Mat image = ReadUnchanged(path, "depth image");
  PINA_INPUT_CHECK(image.depth() == CV_16U && image.channels() == 1,
                   path,
                   ": expected a 16-bit single-channel depth PNG, got ",
                   DescribePixelType(image));
  Image<uint16_t> depth(image.cols, image.rows, 1);
  for (int y = 0; y < image.rows; ++y) {
    const uint16_t* row = image.ptr<uint16_t>(y);
    std::copy(row, row + image.cols, &depth.at(0, y));
  }
  return depth;
}

Image<uint8_t> ReadMaskPng(const std::string& path) {
  const cv::Mat image = ReadUnchanged(path, "mask image");
  PINA_INPUT_CHECK(image.depth() == CV_8U || image.depth() == CV_16U,
                   path,
                   ": expected an 8-bit (or 16-bit) mask image, got ",
                   DescribePixelType(image));
  // A pixel is foreground when any colour channel is nonzero: converting a
  // colour mask with luminance weights could round a dark label colour to 0.
  // Alpha is ignored.
  const int colour_channels = std::min(image.channels(), 3);
  Image<uint8_t> mask(image.cols, image.rows, 1);
  for (int y = 0; y < image.rows; ++y) {
    for (int x = 0; x < image.cols; ++x) {
      int value = 0;
      for (int c = 0; c < colour_channels; ++c) {
        const int channel_value =
            image.depth() == CV_8U
                ? image.ptr<uint8_t>(y)[x * image.channels() + c]
                : std::min<int>(
                      image.ptr<uint16_t>(y)[x * image.channels() + c], 255);
        value = std::max(value, channel_value);
      }
      mask.at(x, y) = static_cast<uint8_t>(value);
    }
  }
  return mask;
}

Image<uint8_t> ReadColorImage(const std::string& path) {
  RequireFile(path, "colour image");
  cv::Mat bgr = cv::imread(path, cv::IMREAD_COLOR);
  PINA_INPUT_CHECK(
      !bgr.empty(),
      path,
      ": cannot decode the colour image (not a PNG/JPEG image or truncated)");
  cv::Mat rgb;
  cv::cvtColor(bgr, rgb, cv::COLOR_BGR2RGB);
  Image<uint8_t> color(rgb.cols, rgb.rows, 3);
  for (int y = 0; y < rgb.rows; ++y) {
    const uint8_t* row = rgb.ptr<uint8_t>(y);
    std::copy(row, row + 3 * rgb.cols, &color.at(0, y));
  }
  return color;
}

void WriteDepthPng(const std::string& path, const Image<uint16_t>& depth) {
  CheckImageSize(depth);
  CHECK_EQ(depth.channels, 1) << "depth images have one channel";
  // cv::Mat over the caller's buffer; imencode only reads it.
  const cv::Mat image(depth.height,
                      depth.width,
                      CV_16UC1,
                      const_cast<uint16_t*>(depth.pixels.data()));
  WriteEncoded(path, image);
}

void WritePng(const std::string& path, const Image<uint8_t>& image) {
  CheckImageSize(image);
  CHECK(image.channels == 1 || image.channels == 3)
      << "WritePng takes grey or RGB images, got " << image.channels
      << " channels";
  const cv::Mat view(image.height,
                     image.width,
                     CV_8UC(image.channels),
                     const_cast<uint8_t*>(image.pixels.data()));
  if (image.channels == 1) {
    WriteEncoded(path, view);
  } else {
    cv::Mat bgr;
    cv::cvtColor(view, bgr, cv::COLOR_RGB2BGR);
    WriteEncoded(path, bgr);
  }
}

}  // namespace pina
