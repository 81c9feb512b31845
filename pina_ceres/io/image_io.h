// PNG input/output through OpenCV, kept behind plain-array types so that public headers do
// not depend on OpenCV. Depth images are 16-bit single channel; masks 8-bit (0 = background).
#ifndef PINA_CERES_IO_IMAGE_IO_H_
#define PINA_CERES_IO_IMAGE_IO_H_

#include <cstdint>
#include <string>
#include <vector>

namespace pina {

template <typename T>
struct Image {
  int width = 0;
  int height = 0;
  int channels = 1;
  std::vector<T> pixels;  // Row-major, channels interleaved.

  Image() = default;
  Image(int width, int height, int channels = 1)
      : width(width), height(height), channels(channels),
        pixels(static_cast<size_t>(width) * height * channels, T(0)) {}
  T& at(int x, int y, int c = 0) {
    return pixels[(static_cast<size_t>(y) * width + x) * channels + c];
  }
  const T& at(int x, int y, int c = 0) const {
    return pixels[(static_cast<size_t>(y) * width + x) * channels + c];
  }
};

// Reads a 16-bit single-channel PNG. Throws InputError naming the file when it is missing,
// unreadable, not 16-bit or not single channel (e.g. "depth/0003.png: expected a 16-bit
// single-channel depth PNG, got 8-bit with 3 channels").
Image<uint16_t> ReadDepthPng(const std::string& path);
// Reads an 8-bit single-channel mask PNG (colour masks are converted to grey).
Image<uint8_t> ReadMaskPng(const std::string& path);
// Reads any 8-bit PNG/JPEG as RGB (3 channels).
Image<uint8_t> ReadColorImage(const std::string& path);

// Atomic writes (temporary file, then rename).
void WriteDepthPng(const std::string& path, const Image<uint16_t>& depth);
// 1 channel (grey) or 3 channels (RGB order).
void WritePng(const std::string& path, const Image<uint8_t>& image);

}  // namespace pina

#endif  // PINA_CERES_IO_IMAGE_IO_H_
