// pina_prepare: turns an RGB-D sequence into per-frame point clouds with PCA
// normals.
//
//   pina_prepare --flagfile=seq.flags --output_dir=OUT
//
// writes OUT/frame_XXXXXX.ply (camera frame: x, y, z, nx, ny, nz, confidence;
// XXXXXX is the frame index) and OUT/pina_prepare.log. The whole input is
// validated before anything is written, and frames are staged in a hidden
// folder and moved into OUT only when every frame succeeded, so a failure never
// leaves partial output.
#include <gflags/gflags.h>
#include <glog/logging.h>

#include <chrono>
#include <cstdio>
#include <filesystem>
#include <string>
#include <vector>

#include "pina_ceres/data/prepared_frame.h"
#include "pina_ceres/data/sequence.h"
#include "pina_ceres/data/sequence_flags.h"
#include "pina_ceres/geometry/mesh_io.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"
#include "pina_ceres/util/tool_main.h"

DEFINE_string(output_dir,
              "",
              "Folder for frame_XXXXXX.ply and pina_prepare.log.");

namespace pina {
namespace {

namespace fs = std::filesystem;

std::string FrameFileName(int frame_index) {
  char name[32];
  std::snprintf(name, sizeof(name), "frame_%06d.ply", frame_index);
  return name;
}

// Removes the staging folder unless Release() was called.
class StagingFolder {
 public:
  explicit StagingFolder(const std::string& path) : path_(path) {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
    CreateDirectories(path_);
  }
  ~StagingFolder() {
    std::error_code ignored;
    fs::remove_all(path_, ignored);
  }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
};

int Run() {
  const SequenceOptions options = SequenceOptionsFromFlags();
  PINA_INPUT_CHECK(!options.output_dir.empty(),
                   "no output folder given (--output_dir)");
  const Sequence sequence = OpenSequence(options);

  CreateDirectories(options.output_dir);
  LogToFile(JoinPath(options.output_dir, "pina_prepare.log"));
  LOG(INFO) << "pina_prepare: " << sequence.frames.size() << " of "
            << sequence.num_depth_images << " frames from " << options.depth_dir
            << ", camera " << sequence.camera.width << "x"
            << sequence.camera.height << " fx=" << sequence.camera.fx
            << " fy=" << sequence.camera.fy << ", " << NumThreads()
            << " threads";

  const StagingFolder staging(
      JoinPath(options.output_dir, ".pina_prepare_staging"));
  const auto start = std::chrono::steady_clock::now();
  // Chunks of a few frames per thread bound memory on long sequences.
  const size_t chunk_size = 2 * static_cast<size_t>(NumThreads());
  int64_t total_raw = 0;
  int64_t total_points = 0;
  std::vector<std::string> written;
  for (size_t begin = 0; begin < sequence.frames.size(); begin += chunk_size) {
    const size_t end = std::min(sequence.frames.size(), begin + chunk_size);
    const std::vector<SequenceFrame> chunk(sequence.frames.begin() + begin,
                                           sequence.frames.begin() + end);
    const std::vector<PreparedFrame> prepared = PrepareFrames(sequence, chunk);
    for (const PreparedFrame& frame : prepared) {
      const std::string name = FrameFileName(frame.frame_index);
      WritePointCloudPly(JoinPath(staging.path(), name),
                         frame.points,
                         frame.normals,
                         frame.confidence);
      written.push_back(name);
      total_raw += frame.stats.raw_points;
      total_points += frame.stats.cleaned_points;
      LOG(INFO) << FormatFrameStats(frame);
    }
  }
  for (const std::string& name : written) {
    std::error_code error;
    fs::rename(JoinPath(staging.path(), name),
               JoinPath(options.output_dir, name),
               error);
    PINA_INPUT_CHECK(!error,
                     "cannot move ",
                     name,
                     " into '",
                     options.output_dir,
                     "': ",
                     error.message());
  }
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  LOG(INFO) << "total: " << written.size() << " frames, " << total_raw
            << " valid pixels -> " << total_points << " points, " << seconds
            << " s (" << 1e3 * seconds / std::max<size_t>(1, written.size())
            << " ms per frame), in " << options.output_dir;
  return 0;
}

}  // namespace
}  // namespace pina

int main(int argc, char** argv) {
  return pina::RunTool(
      argc,
      argv,
      "Turns an RGB-D sequence into one point cloud per frame: depth "
      "back-projected under the mask, outliers removed (PCL), PCA normals "
      "(FLANN k-NN) with their confidence; writes "
      "OUT/frame_NNNNNN.ply and pina_prepare.log, only when every frame "
      "succeeded.\n"
      "\n"
      "Example:\n"
      "  pina_prepare --flagfile=data_samples/walk/seq.flags "
      "--output_dir=out/prepared",
      pina::Run);
}
