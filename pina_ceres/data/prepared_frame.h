// PreparedFrame: one depth frame turned into what fitting consumes, a cleaned
// camera-frame point cloud with oriented PCA normals and their confidence, plus
// statistics.
#ifndef PINA_CERES_DATA_PREPARED_FRAME_H_
#define PINA_CERES_DATA_PREPARED_FRAME_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/data/sequence.h"

namespace pina {

struct PreparedFrameStats {
  int64_t mask_pixels = 0;     // Foreground pixels (all pixels without a mask).
  int64_t raw_points = 0;      // Pixels with a valid depth inside the mask.
  int64_t cleaned_points = 0;  // After voxel down-sampling and outlier removal.
  double load_seconds = 0;     // Decoding and back-projection.
  double cleaning_seconds = 0;  // PCL filters.
  double normals_seconds = 0;   // k-NN search and PCA.
  double total_seconds() const {
    return load_seconds + cleaning_seconds + normals_seconds;
  }
};

struct PreparedFrame {
  int frame_index = 0;      // SequenceFrame::index.
  std::string source_file;  // The depth PNG.
  // Camera frame (x right, y down, z forward), metres; one normal/confidence
  // per point.
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;  // Unit, facing the camera.
  std::vector<float> confidence;  // Planarity in [0, 1] (see data/normals.h).
  PreparedFrameStats stats;
  // Empty `points` (EmptyFramePolicy::kKeep only): one line naming the file
  // and why (an empty mask, no valid depth, nothing left after cleaning).
  std::string skip_reason;
  bool usable() const { return !points.empty(); }
};

// Loads, cleans and estimates normals for one frame; inner loops use
// NumThreads(). A frame without person points is an InputError naming the file
// (EmptyFramePolicy::kThrow) or comes back without points and with
// `skip_reason` set (kKeep; also when cleaning leaves no point). Unreadable
// images and size or pixel-type mismatches always throw.
PreparedFrame PrepareFrame(
    const Sequence& sequence,
    const SequenceFrame& frame,
    EmptyFramePolicy empty_frames = EmptyFramePolicy::kThrow);

// All frames of the sequence. Parallel over frames (each frame serial): the PCL
// filters are single-threaded, so frame-level parallelism keeps both cores busy
// for the whole frame; measured in bench/normals_bench.cc. `frames` empty:
// sequence.frames. `empty_frames` as for PrepareFrame.
std::vector<PreparedFrame> PrepareFrames(
    const Sequence& sequence,
    const std::vector<SequenceFrame>& frames = {},
    EmptyFramePolicy empty_frames = EmptyFramePolicy::kThrow);

// "frame 3 (000003.png): 152340 valid of 160000 mask pixels -> 150112 points,
// load 9 ms, ...".
std::string FormatFrameStats(const PreparedFrame& frame);

}  // namespace pina

#endif  // PINA_CERES_DATA_PREPARED_FRAME_H_
