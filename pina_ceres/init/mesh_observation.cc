#include "pina_ceres/init/mesh_observation.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <exception>
#include <filesystem>
#include <map>
#include <utility>

#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

namespace fs = std::filesystem;

std::string Lowercase(std::string text) {
  for (char& c : text) {
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  }
  return text;
}

// The stem's number when it is all digits (and fits an int), else -1.
int StemNumber(const std::string& stem) {
  if (stem.empty() || stem.size() > 9) return -1;
  for (char c : stem) {
    if (!std::isdigit(static_cast<unsigned char>(c))) return -1;
  }
  return std::stoi(stem);
}

}  // namespace

FrameObservation MeshObservation(const std::string& name,
                                 const TriangleMesh& mesh,
                                 int max_points,
                                 uint64_t seed) {
  CHECK_GT(max_points, 0);
  const double area = mesh.num_faces() > 0 ? mesh.SurfaceArea() : 0.0;
  FrameObservation frame;
  if (mesh.num_faces() == 0) {
    frame = UnusableFrameObservation(name, name + ": the mesh has no faces");
  } else if (!(area > 0) || !std::isfinite(area)) {
    frame = UnusableFrameObservation(
        name, StrCat(name, ": the mesh has surface area ", area));
  } else {
    frame.name = name;
    frame.points = SampleSurface(mesh, max_points, seed).points;
  }
  frame.whole_surface = true;
  return frame;
}

MeshSequence OpenMeshSequence(const MeshSequenceOptions& options) {
  MeshSequence sequence;
  sequence.options = options;
  PINA_INPUT_CHECK(!options.mesh_dir.empty(), "no mesh folder given");
  RequireDirectory(options.mesh_dir, "mesh folder");
  PINA_INPUT_CHECK(std::isfinite(options.scale) && options.scale > 0,
                   "the mesh scale must be positive, got ",
                   options.scale);

  std::vector<std::string> files;
  for (const fs::directory_entry& entry :
       fs::directory_iterator(options.mesh_dir)) {
    const std::string extension = Lowercase(entry.path().extension().string());
    if (entry.is_regular_file() && (extension == ".ply" || extension == ".obj"))
      files.push_back(entry.path().string());
  }
  PINA_INPUT_CHECK(!files.empty(),
                   "mesh folder '",
                   options.mesh_dir,
                   "' has no .ply or .obj files");
  std::sort(files.begin(), files.end());
  sequence.num_mesh_files = static_cast<int>(files.size());

  // Frame numbers from the stems when all are numbers (ordered by number),
  // otherwise the positions in name order.
  std::vector<std::pair<int, std::string>> numbered;
  for (const std::string& file : files) {
    const int number = StemNumber(fs::path(file).stem().string());
    if (number < 0) {
      numbered.clear();
      break;
    }
    numbered.emplace_back(number, file);
  }
  if (numbered.empty()) {
    for (size_t i = 0; i < files.size(); ++i) {
      numbered.emplace_back(static_cast<int>(i), files[i]);
    }
  }
  std::stable_sort(
      numbered.begin(), numbered.end(), [](const auto& a, const auto& b) {
        return a.first < b.first;
      });
  for (size_t i = 1; i < numbered.size(); ++i) {
    PINA_INPUT_CHECK(numbered[i].first != numbered[i - 1].first,
                     numbered[i - 1].second,
                     " and ",
                     numbered[i].second,
                     " are both frame ",
                     numbered[i].first,
                     " (one mesh per frame)");
  }

  // Frame selection, as in OpenSequence.
  const int num_files = sequence.num_mesh_files;
  const int last = options.last_frame < 0 ? num_files - 1 : options.last_frame;
  PINA_INPUT_CHECK(options.frame_stride >= 1,
                   "frame_stride must be at least 1, got ",
                   options.frame_stride);
  PINA_INPUT_CHECK(options.first_frame >= 0 && options.first_frame <= last &&
                       last < num_files,
                   "the frame range [",
                   options.first_frame,
                   ", ",
                   options.last_frame,
                   "] selects no frame of the ",
                   num_files,
                   " meshes in '",
                   options.mesh_dir,
                   "' (valid positions 0..",
                   num_files - 1,
                   ")");
  std::vector<int> positions;
  for (int i = options.first_frame; i <= last; i += options.frame_stride) {
    positions.push_back(i);
    sequence.frames.push_back({numbered[i].first, numbered[i].second});
  }

  if (!options.init_poses_path.empty()) {
    PoseSequence all = ReadPoseSequence(options.init_poses_path);
    const int num_rows = all.num_frames();
    const int num_selected = static_cast<int>(sequence.frames.size());
    PINA_INPUT_CHECK(num_rows == num_selected || num_rows == num_files,
                     options.init_poses_path,
                     ": has poses for ",
                     num_rows,
                     " frames but ",
                     num_selected,
                     " frames are selected (of ",
                     num_files,
                     " meshes in '",
                     options.mesh_dir,
                     "')");
    if (num_rows == num_selected) {
      sequence.initial_poses = std::move(all);
    } else {
      sequence.initial_poses.betas = all.betas;
      for (int position : positions) {
        sequence.initial_poses.poses.push_back(all.poses[position]);
        sequence.initial_poses.translations.push_back(
            all.translations[position]);
      }
    }
  }
  return sequence;
}

std::vector<FrameObservation> LoadMeshObservations(const MeshSequence& sequence,
                                                   int max_points) {
  PINA_INPUT_CHECK(max_points > 0, "max_points must be positive");
  const int num_frames = static_cast<int>(sequence.frames.size());
  std::vector<FrameObservation> frames(num_frames);
  // Errors kept per frame so that the first bad file in frame order is the
  // one reported, whatever the thread timing.
  std::vector<std::exception_ptr> errors(num_frames);
  ParallelFor(0, num_frames, [&](int64_t f) {
    try {
      const MeshFrame& frame = sequence.frames[f];
      TriangleMesh mesh = ReadMesh(frame.path);
      for (Eigen::Vector3d& vertex : mesh.vertices) {
        vertex *= sequence.options.scale;
      }
      frames[f] =
          MeshObservation(frame.path, mesh, max_points, 1 + frame.index);
    } catch (...) {
      errors[f] = std::current_exception();
    }
  });
  for (const std::exception_ptr& error : errors) {
    if (error) std::rethrow_exception(error);
  }
  // As for depth: a folder with nothing to fit is an input error, not a fit
  // of no frames.
  const bool any_usable =
      std::any_of(frames.begin(), frames.end(), [](const FrameObservation& f) {
        return f.usable();
      });
  PINA_INPUT_CHECK(any_usable,
                   "no mesh in '",
                   sequence.options.mesh_dir,
                   "' has a surface to fit (",
                   frames.front().skip_reason,
                   num_frames > 1 ? ", ..." : "",
                   ")");
  return frames;
}

}  // namespace pina
