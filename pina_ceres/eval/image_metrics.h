// Image agreement inside a mask, for colour against ground truth (rendered
// avatar views against synthetic colour frames): PSNR and SSIM on 8-bit RGB.
#ifndef PINA_CERES_EVAL_IMAGE_METRICS_H_
#define PINA_CERES_EVAL_IMAGE_METRICS_H_

#include <cstdint>

#include "pina_ceres/io/image_io.h"

namespace pina {

// 10 log10(255^2 / MSE), the MSE over the three channels of the pixels where
// `mask` is nonzero (every pixel when `mask` is empty). Infinity for equal
// images. CHECK-fails on images of different sizes, not RGB, or no pixel.
double MaskedPsnr(const Image<uint8_t>& image,
                  const Image<uint8_t>& reference,
                  const Image<uint8_t>& mask);

// SSIM (Wang et al. 2004) of the luma Y = 0.299 R + 0.587 G + 0.114 B, with
// the usual 11 x 11 Gaussian window (sigma 1.5, borders clamped), C1 =
// (0.01 * 255)^2 and C2 = (0.03 * 255)^2, averaged over the pixels where
// `mask` is nonzero (every pixel when it is empty). The windows see the
// pixels around the mask too, so a silhouette that is off counts. Same
// CHECKs as MaskedPsnr.
double MaskedSsim(const Image<uint8_t>& image,
                  const Image<uint8_t>& reference,
                  const Image<uint8_t>& mask);

}  // namespace pina

#endif  // PINA_CERES_EVAL_IMAGE_METRICS_H_
