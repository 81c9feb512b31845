#include "pina_ceres/eval/image_metrics.h"

#include <gtest/gtest.h>

#include <cmath>

namespace pina {
namespace {

Image<uint8_t> Stripes(int width, int height) {
  Image<uint8_t> image(width, height, 3);
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      for (int c = 0; c < 3; ++c) {
        image.at(x, y, c) = ((x / 4) % 2 == 0 ? 200 : 40) + 10 * c;
      }
    }
  }
  return image;
}

TEST(ImageMetrics, PsnrOfAKnownErrorInsideTheMask) {
  const Image<uint8_t> reference = Stripes(40, 30);
  Image<uint8_t> image = reference;
  Image<uint8_t> mask(40, 30);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 20; ++x) {
      mask.at(x, y) = 255;
      for (int c = 0; c < 3; ++c) image.at(x, y, c) += 5;  // MSE 25 inside.
    }
    for (int x = 20; x < 40; ++x) image.at(x, y, 0) = 0;  // Outside: ignored.
  }
  EXPECT_NEAR(MaskedPsnr(image, reference, mask),
              10 * std::log10(255.0 * 255.0 / 25.0),
              1e-9);
  EXPECT_TRUE(std::isinf(MaskedPsnr(reference, reference, Image<uint8_t>())));
}

TEST(ImageMetrics, SsimIsOneForEqualImagesAndLowForLostDetail) {
  const Image<uint8_t> reference = Stripes(40, 30);
  EXPECT_NEAR(MaskedSsim(reference, reference, Image<uint8_t>()), 1.0, 1e-12);
  // The mean colour everywhere: the same mean luma, no structure.
  Image<uint8_t> flat(40, 30, 3);
  for (int y = 0; y < 30; ++y) {
    for (int x = 0; x < 40; ++x) {
      for (int c = 0; c < 3; ++c) flat.at(x, y, c) = 120 + 10 * c;
    }
  }
  EXPECT_LT(MaskedSsim(flat, reference, Image<uint8_t>()), 0.1);
  // A small brightness offset keeps most of the structure.
  Image<uint8_t> brighter = reference;
  for (uint8_t& value : brighter.pixels) value += 4;
  EXPECT_GT(MaskedSsim(brighter, reference, Image<uint8_t>()), 0.95);
}

}  // namespace
}  // namespace pina
