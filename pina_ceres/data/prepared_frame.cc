// Per-frame preparation pipeline (see prepared_frame.h).
#include "pina_ceres/data/prepared_frame.h"

#include <chrono>
#include <filesystem>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

double SecondsSince(std::chrono::steady_clock::time_point start) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
      .count();
}

}  // namespace

PreparedFrame PrepareFrame(const Sequence& sequence,
                           const SequenceFrame& frame,
                           EmptyFramePolicy empty_frames) {
  PreparedFrame prepared;
  prepared.frame_index = frame.index;
  prepared.source_file = frame.depth_path;

  auto start = std::chrono::steady_clock::now();
  BackProjectedDepth depth = LoadRgbdPoints(frame.depth_path,
                                            frame.mask_path,
                                            sequence.camera,
                                            sequence.options.depth,
                                            nullptr,
                                            empty_frames);
  prepared.skip_reason = depth.empty_reason;
  prepared.stats.mask_pixels = depth.num_mask_pixels;
  prepared.stats.raw_points = static_cast<int64_t>(depth.points.size());
  prepared.stats.load_seconds = SecondsSince(start);
  if (depth.points.empty()) return prepared;  // kKeep: skip_reason is set.

  start = std::chrono::steady_clock::now();
  prepared.points = CleanPointCloud(depth.points, sequence.options.cleaning);
  prepared.stats.cleaned_points = static_cast<int64_t>(prepared.points.size());
  prepared.stats.cleaning_seconds = SecondsSince(start);
  if (prepared.points.empty()) {
    prepared.skip_reason = StrCat(frame.depth_path,
                                  ": no point left after cleaning (",
                                  depth.points.size(),
                                  " valid depth points)");
  }

  start = std::chrono::steady_clock::now();
  EstimateNormals(prepared.points,
                  sequence.options.normals,
                  &prepared.normals,
                  &prepared.confidence);
  prepared.stats.normals_seconds = SecondsSince(start);
  return prepared;
}

std::vector<PreparedFrame> PrepareFrames(
    const Sequence& sequence,
    const std::vector<SequenceFrame>& frames,
    EmptyFramePolicy empty_frames) {
  const std::vector<SequenceFrame>& selected =
      frames.empty() ? sequence.frames : frames;
  std::vector<PreparedFrame> prepared(selected.size());
  ParallelFor(0, static_cast<int64_t>(selected.size()), [&](int64_t i) {
    prepared[i] = PrepareFrame(sequence, selected[i], empty_frames);
  });
  return prepared;
}

std::string FormatFrameStats(const PreparedFrame& frame) {
  const PreparedFrameStats& stats = frame.stats;
  return StrCat("frame ",
                frame.frame_index,
                " (",
                std::filesystem::path(frame.source_file).filename().string(),
                "): ",
                stats.raw_points,
                " valid of ",
                stats.mask_pixels,
                " mask pixels -> ",
                stats.cleaned_points,
                " points, load ",
                static_cast<int>(1e3 * stats.load_seconds),
                " ms, clean ",
                static_cast<int>(1e3 * stats.cleaning_seconds),
                " ms, normals ",
                static_cast<int>(1e3 * stats.normals_seconds),
                " ms");
}

}  // namespace pina
