#include "pina_ceres/init/sequence_init.h"

#include <glog/logging.h>

#include "pina_ceres/data/rgbd_frame.h"
#include "pina_ceres/io/image_io.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

std::vector<FrameObservation> LoadFrameObservations(
    const Sequence& sequence,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    const std::string& keypoints_dir) {
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<FrameObservation> frames(num_frames);
  ParallelFor(0, num_frames, [&](int64_t f) {
    const SequenceFrame& frame = sequence.frames[f];
    Image<uint8_t> mask;
    const BackProjectedDepth depth = LoadRgbdPoints(frame.depth_path,
                                                    frame.mask_path,
                                                    sequence.camera,
                                                    sequence.options.depth,
                                                    &mask);
    frames[f] = MakeFrameObservation(frame.depth_path,
                                     depth.points,
                                     depth.pixels,
                                     frame.mask_path.empty() ? nullptr : &mask,
                                     sequence.camera,
                                     cam_from_world,
                                     max_points,
                                     1 + frame.index);
    if (!keypoints_dir.empty()) {
      frames[f].keypoints = ReadOpenPoseKeypoints(
          OpenPoseKeypointsPath(keypoints_dir, frame.depth_path));
      frames[f].has_keypoints = true;
    }
  });
  return frames;
}

void WritePosesWithValidity(const std::string& path,
                            const PoseSequence& sequence,
                            const std::vector<bool>& valid,
                            const std::string& error_name,
                            const std::vector<double>& errors) {
  const int num_frames = sequence.num_frames();
  CHECK_EQ(static_cast<int>(sequence.translations.size()), num_frames);
  CHECK_EQ(static_cast<int>(valid.size()), num_frames);
  CHECK_EQ(static_cast<int>(errors.size()), num_frames);
  NpzArchive arrays;
  NpyArray& poses = arrays["poses"];
  poses.shape = {num_frames, kNumPoseParameters};
  NpyArray& trans = arrays["trans"];
  trans.shape = {num_frames, 3};
  NpyArray& valid_array = arrays["valid"];
  valid_array.shape = {num_frames};
  valid_array.dtype = "|u1";
  NpyArray& error_array = arrays[error_name];
  error_array.shape = {num_frames};
  for (int f = 0; f < num_frames; ++f) {
    for (int k = 0; k < kNumPoseParameters; ++k) {
      poses.values.push_back(sequence.poses[f][k]);
    }
    for (int k = 0; k < 3; ++k) {
      trans.values.push_back(sequence.translations[f][k]);
    }
    valid_array.values.push_back(valid[f] ? 1 : 0);
    error_array.values.push_back(errors[f]);
  }
  NpyArray& betas = arrays["betas"];
  betas.shape = {sequence.betas.size()};
  betas.values.assign(sequence.betas.data(),
                      sequence.betas.data() + sequence.betas.size());
  WriteNpz(path, arrays);
}

void WriteInitPoses(const std::string& path, const BodyFitResult& result) {
  WritePosesWithValidity(
      path, result.poses, result.valid, "fit_rms", result.fit_rms);
}

std::vector<bool> ReadInitPosesValidity(const Sequence& sequence) {
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<bool> result(num_frames, true);
  const std::string& path = sequence.options.init_poses_path;
  if (path.empty()) return result;
  const NpzArchive arrays = ReadNpz(path);
  const auto valid = arrays.find("valid");
  if (valid == arrays.end()) return result;
  const std::vector<double>& values = valid->second.values;
  const int count = static_cast<int>(values.size());
  PINA_INPUT_CHECK(count == num_frames || count == sequence.num_depth_images,
                   path,
                   ": 'valid' has ",
                   count,
                   " entries, expected one per selected frame (",
                   num_frames,
                   ") or per depth image (",
                   sequence.num_depth_images,
                   ")");
  for (int f = 0; f < num_frames; ++f) {
    const int row = count == num_frames ? f : sequence.frames[f].index;
    result[f] = values[row] != 0;
  }
  return result;
}

}  // namespace pina
