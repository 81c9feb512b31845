// PSNR and SSIM inside a mask: squared errors, and separable Gaussian
// filtering of the luma statistics.
#include "pina_ceres/eval/image_metrics.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <vector>

namespace pina {
namespace {

void CheckImages(const Image<uint8_t>& image,
                 const Image<uint8_t>& reference,
                 const Image<uint8_t>& mask) {
  CHECK(image.width == reference.width && image.height == reference.height);
  CHECK(image.channels == 3 && reference.channels == 3);
  CHECK(mask.pixels.empty() ||
        (mask.width == image.width && mask.height == image.height &&
         mask.channels == 1));
}

bool InMask(const Image<uint8_t>& mask, int x, int y) {
  return mask.pixels.empty() || mask.at(x, y) != 0;
}

std::vector<double> Luma(const Image<uint8_t>& image) {
  std::vector<double> luma(static_cast<size_t>(image.width) * image.height);
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      luma[static_cast<size_t>(y) * image.width + x] =
          0.299 * image.at(x, y, 0) + 0.587 * image.at(x, y, 1) +
          0.114 * image.at(x, y, 2);
    }
  }
  return luma;
}

// One pass of the 11-tap Gaussian (sigma 1.5) along x (step 1) or y (step
// width), borders clamped.
std::vector<double> GaussianPass(const std::vector<double>& values,
                                 int width,
                                 int height,
                                 bool along_x) {
  constexpr int kRadius = 5;
  constexpr double kSigma = 1.5;
  double taps[2 * kRadius + 1];
  double total = 0;
  for (int k = -kRadius; k <= kRadius; ++k) {
    taps[k + kRadius] = std::exp(-0.5 * k * k / (kSigma * kSigma));
    total += taps[k + kRadius];
  }
  std::vector<double> result(values.size());
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      double sum = 0;
      for (int k = -kRadius; k <= kRadius; ++k) {
        const int xx = along_x ? std::clamp(x + k, 0, width - 1) : x;
        const int yy = along_x ? y : std::clamp(y + k, 0, height - 1);
        sum += taps[k + kRadius] * values[static_cast<size_t>(yy) * width + xx];
      }
      result[static_cast<size_t>(y) * width + x] = sum / total;
    }
  }
  return result;
}

std::vector<double> GaussianBlur(const std::vector<double>& values,
                                 int width,
                                 int height) {
  return GaussianPass(
      GaussianPass(values, width, height, true), width, height, false);
}

}  // namespace

double MaskedPsnr(const Image<uint8_t>& image,
                  const Image<uint8_t>& reference,
                  const Image<uint8_t>& mask) {
  CheckImages(image, reference, mask);
  double squared = 0;
  int64_t count = 0;
  for (int y = 0; y < image.height; ++y) {
    for (int x = 0; x < image.width; ++x) {
      if (!InMask(mask, x, y)) continue;
      for (int c = 0; c < 3; ++c) {
        const double d = double(image.at(x, y, c)) - reference.at(x, y, c);
        squared += d * d;
      }
      count += 3;
    }
  }
  CHECK_GT(count, 0) << "MaskedPsnr: the mask has no pixel";
  if (squared == 0) return std::numeric_limits<double>::infinity();
  return 10.0 * std::log10(255.0 * 255.0 / (squared / count));
}

double MaskedSsim(const Image<uint8_t>& image,
                  const Image<uint8_t>& reference,
                  const Image<uint8_t>& mask) {
  CheckImages(image, reference, mask);
  const int width = image.width, height = image.height;
  const std::vector<double> a = Luma(image), b = Luma(reference);
  std::vector<double> aa(a.size()), bb(a.size()), ab(a.size());
  for (size_t i = 0; i < a.size(); ++i) {
    aa[i] = a[i] * a[i];
    bb[i] = b[i] * b[i];
    ab[i] = a[i] * b[i];
  }
  const std::vector<double> mean_a = GaussianBlur(a, width, height);
  const std::vector<double> mean_b = GaussianBlur(b, width, height);
  const std::vector<double> mean_aa = GaussianBlur(aa, width, height);
  const std::vector<double> mean_bb = GaussianBlur(bb, width, height);
  const std::vector<double> mean_ab = GaussianBlur(ab, width, height);
  const double c1 = std::pow(0.01 * 255, 2), c2 = std::pow(0.03 * 255, 2);
  double sum = 0;
  int64_t count = 0;
  for (int y = 0; y < height; ++y) {
    for (int x = 0; x < width; ++x) {
      if (!InMask(mask, x, y)) continue;
      const size_t i = static_cast<size_t>(y) * width + x;
      const double var_a = mean_aa[i] - mean_a[i] * mean_a[i];
      const double var_b = mean_bb[i] - mean_b[i] * mean_b[i];
      const double covariance = mean_ab[i] - mean_a[i] * mean_b[i];
      sum += (2 * mean_a[i] * mean_b[i] + c1) * (2 * covariance + c2) /
             ((mean_a[i] * mean_a[i] + mean_b[i] * mean_b[i] + c1) *
              (var_a + var_b + c2));
      ++count;
    }
  }
  CHECK_GT(count, 0) << "MaskedSsim: the mask has no pixel";
  return sum / count;
}

}  // namespace pina
