#include "pina_ceres/fit/joint_fit_checkpoint.h"

#include <glog/logging.h>

#include <cinttypes>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <sstream>

#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

const char kMagic[] = "pina_joint_fit_checkpoint";
const char kManifestName[] = "checkpoint.txt";
// JointFitIteration::stage by its code in the history file.
const char* const kStages[] = {"poses", "networks"};
constexpr int kNumStages = 2;
constexpr int kIterationColumns = 5;

// 17 significant digits: every double reads back as itself.
std::string Exact(double value) {
  char text[32];
  std::snprintf(text, sizeof(text), "%.17g", value);
  return text;
}

// Every option that changes what a round does: a fit continued with other
// values would not be the fit the checkpoint belongs to. (max_rounds and
// time_limit_seconds only say when to stop.)
std::vector<std::pair<std::string, std::string>> CheckpointedOptions(
    const JointFitOptions& options) {
  const PretrainSolverOptions& solver = options.network_solver;
  return {
      {"surface_points", std::to_string(options.surface_points)},
      {"normal_points", std::to_string(options.normal_points)},
      {"off_surface_points", std::to_string(options.off_surface_points)},
      {"eikonal_points", std::to_string(options.eikonal_points)},
      {"off_surface_padding", Exact(options.off_surface_padding)},
      {"off_surface_min_body_distance",
       Exact(options.off_surface_min_body_distance)},
      {"off_surface_min_observation_distance",
       Exact(options.off_surface_min_observation_distance)},
      {"eikonal_sigma", Exact(options.eikonal_sigma)},
      {"free_space",
       StrCat(options.free_space_points,
              ',',
              Exact(options.free_space_sigma),
              ',',
              Exact(options.free_space_depth_margin),
              ',',
              Exact(options.free_space_min_observation_distance),
              ',',
              Exact(options.free_space_cell_size),
              ',',
              Exact(options.free_space_margin),
              ',',
              Exact(options.free_space_weight))},
      {"sdf_weight", Exact(options.sdf_weight)},
      {"normal_weight", Exact(options.normal_weight)},
      {"off_surface_weight", Exact(options.off_surface_weight)},
      {"eikonal_weight", Exact(options.eikonal_weight)},
      {"sdf_loss_scale", Exact(options.sdf_loss_scale)},
      {"normal_loss_scale", Exact(options.normal_loss_scale)},
      {"initial_pose_rotation_weight",
       Exact(options.initial_pose_rotation_weight)},
      {"initial_pose_translation_weight",
       Exact(options.initial_pose_translation_weight)},
      {"temporal_rotation_weight", Exact(options.temporal_rotation_weight)},
      {"temporal_translation_weight",
       Exact(options.temporal_translation_weight)},
      {"pose_iterations", std::to_string(options.pose_iterations)},
      {"network_iterations", std::to_string(options.network_iterations)},
      {"network_solver",
       StrCat(static_cast<int>(solver.line_search_direction),
              ',',
              static_cast<int>(solver.line_search_type),
              ',',
              static_cast<int>(solver.nonlinear_conjugate_gradient_type),
              ',',
              solver.max_lbfgs_rank,
              ',',
              solver.use_approximate_eigenvalue_bfgs_scaling)},
      {"optimize_poses", std::to_string(options.optimize_poses)},
      {"optimize_networks", std::to_string(options.optimize_networks)},
      {"optimize_skinning", std::to_string(options.optimize_skinning)},
      {"pose_step_normals", std::to_string(options.pose_step_normals)},
      {"frames_per_round", std::to_string(options.frames_per_round)},
      {"skinning_prior",
       StrCat(Exact(options.skinning_prior.weight),
              ',',
              Exact(options.skinning_prior.smoothness_weight),
              ',',
              Exact(options.skinning_prior.smoothness_sigma),
              ',',
              options.skinning_prior.box_points,
              ',',
              options.skinning_prior.root_points)},
      {"num_evaluation_points", std::to_string(options.num_evaluation_points)},
      {"seed", std::to_string(options.seed)},
  };
}

// FNV-1a over the frames' point and normal coordinates (bit patterns).
uint64_t ObservationsFingerprint(const std::vector<FitObservation>& frames) {
  uint64_t hash = 14695981039346656037ull;
  const auto add = [&hash](const void* data, size_t size) {
    const unsigned char* bytes = static_cast<const unsigned char*>(data);
    for (size_t i = 0; i < size; ++i) {
      hash = (hash ^ bytes[i]) * 1099511628211ull;
    }
  };
  for (const FitObservation& frame : frames) {
    const int64_t count = frame.points.cols();
    add(&count, sizeof(count));
    add(frame.points.data(), sizeof(double) * frame.points.size());
    add(frame.normals.data(), sizeof(double) * frame.normals.size());
    // The camera decides the free-space samples.
    if (frame.camera.has_value()) {
      const CameraIntrinsics& k = frame.camera->intrinsics;
      const double intrinsics[] = {static_cast<double>(k.width),
                                   static_cast<double>(k.height),
                                   k.fx,
                                   k.fy,
                                   k.cx,
                                   k.cy};
      add(intrinsics, sizeof(intrinsics));
      const Eigen::Matrix4d pose = frame.camera->cam_from_world.matrix();
      add(pose.data(), sizeof(double) * 16);
    }
  }
  return hash;
}

bool SamePoses(const PoseSequence& a, const PoseSequence& b) {
  return a.poses == b.poses && a.translations == b.translations;
}

// The manifest's lines as key -> value (the rest of the line after the
// first space), in the order read.
struct Manifest {
  std::string path;
  std::vector<std::pair<std::string, std::string>> entries;

  // The value of the one line with `key`; InputError when there is none.
  const std::string& Get(const std::string& key) const {
    for (const auto& [name, value] : entries) {
      if (name == key) return value;
    }
    throw InputError(StrCat(path, ": no line '", key, " ...'"));
  }
  int64_t GetInteger(const std::string& key) const {
    const std::string& text = Get(key);
    char* end = nullptr;
    const long long value = std::strtoll(text.c_str(), &end, 10);
    PINA_INPUT_CHECK(!text.empty() && *end == '\0',
                     path,
                     ": '",
                     key,
                     "' is not an integer: '",
                     text,
                     "'");
    return value;
  }
  double GetDouble(const std::string& key) const {
    const std::string& text = Get(key);
    char* end = nullptr;
    const double value = std::strtod(text.c_str(), &end);
    PINA_INPUT_CHECK(!text.empty() && *end == '\0',
                     path,
                     ": '",
                     key,
                     "' is not a number: '",
                     text,
                     "'");
    return value;
  }
  // A data file's name, checked to stay inside the checkpoint's folder.
  std::string GetFile(const std::string& key) const {
    const std::string& name = Get(key);
    PINA_INPUT_CHECK(!name.empty() && name.find('/') == std::string::npos,
                     path,
                     ": '",
                     key,
                     "' is not a file name: '",
                     name,
                     "'");
    return name;
  }
};

Manifest ParseManifest(const std::string& path) {
  const std::string text = ReadFileToString(path);
  PINA_INPUT_CHECK(text.rfind(StrCat(kMagic, ' '), 0) == 0,
                   path,
                   ": not a stage-2 checkpoint (no '",
                   kMagic,
                   "' line first)");
  const std::string end = "\nend\n";
  PINA_INPUT_CHECK(
      text.size() >= end.size() &&
          text.compare(text.size() - end.size(), end.size(), end) == 0,
      path,
      ": truncated (no 'end' line last)");
  Manifest manifest;
  manifest.path = path;
  std::istringstream lines(text.substr(0, text.size() - end.size() + 1));
  for (std::string line; std::getline(lines, line);) {
    const size_t space = line.find(' ');
    PINA_INPUT_CHECK(space != std::string::npos && space > 0,
                     path,
                     ": line ",
                     manifest.entries.size() + 1,
                     " is not 'key value': '",
                     line,
                     "'");
    manifest.entries.emplace_back(line.substr(0, space),
                                  line.substr(space + 1));
  }
  const int64_t version = manifest.GetInteger(kMagic);
  PINA_INPUT_CHECK(version == kJointFitCheckpointVersion,
                   path,
                   ": checkpoint format version ",
                   version,
                   ", this build reads version ",
                   kJointFitCheckpointVersion);
  return manifest;
}

// The data files a manifest names, by key.
const char* const kFileKeys[] = {"avatar", "poses", "initial_poses", "history"};

std::string GenerationName(int64_t generation) {
  char text[24];
  std::snprintf(
      text, sizeof(text), "%06lld", static_cast<long long>(generation));
  return text;
}

NpzArchive HistoryArrays(const JointFitState& state) {
  NpzArchive arrays;
  NpyArray& errors = arrays["initial_errors"];
  errors.shape = {static_cast<int64_t>(state.initial_errors.size()), 2};
  for (const FrameSurfaceError& error : state.initial_errors) {
    errors.values.push_back(error.mean_abs_sdf);
    errors.values.push_back(error.without_root_fraction);
  }
  NpyArray& iterations = arrays["iterations"];
  iterations.shape = {static_cast<int64_t>(state.iterations.size()),
                      kIterationColumns};
  for (const JointFitIteration& row : state.iterations) {
    int stage = 0;
    while (stage < kNumStages && row.stage != kStages[stage]) ++stage;
    CHECK_LT(stage, kNumStages) << "unknown stage '" << row.stage << "'";
    iterations.values.insert(iterations.values.end(),
                             {static_cast<double>(row.round),
                              static_cast<double>(stage),
                              static_cast<double>(row.iteration),
                              row.seconds,
                              row.cost});
  }
  return arrays;
}

void ReadHistory(const std::string& path,
                 int num_frames,
                 JointFitState* state) {
  const NpzArchive arrays = ReadNpz(path);
  const NpyArray& errors = RequireArray(
      arrays, path, "initial_errors", {num_frames, 2}, "(frames, 2)");
  state->initial_errors.resize(num_frames);
  for (int f = 0; f < num_frames; ++f) {
    state->initial_errors[f].mean_abs_sdf = errors.values[2 * f];
    state->initial_errors[f].without_root_fraction = errors.values[2 * f + 1];
  }
  const NpyArray& iterations = RequireArray(
      arrays, path, "iterations", {-1, kIterationColumns}, "(M, 5)");
  RequireFiniteValues(iterations, path, "iterations");
  const int64_t num_rows = iterations.shape[0];
  state->iterations.resize(num_rows);
  for (int64_t i = 0; i < num_rows; ++i) {
    const double* row = &iterations.values[kIterationColumns * i];
    const int stage = static_cast<int>(row[1]);
    PINA_INPUT_CHECK(stage >= 0 && stage < kNumStages && stage == row[1],
                     path,
                     ": iteration row ",
                     i,
                     " has stage code ",
                     row[1]);
    JointFitIteration& iteration = state->iterations[i];
    iteration.round = static_cast<int>(row[0]);
    iteration.stage = kStages[stage];
    iteration.iteration = static_cast<int>(row[2]);
    iteration.seconds = row[3];
    iteration.cost = row[4];
  }
}

}  // namespace

std::string JointFitCheckpointManifest(const std::string& dir) {
  return JoinPath(dir, kManifestName);
}

JointFitCheckpoint MakeJointFitCheckpoint(
    const JointFitState& state,
    const std::vector<FitObservation>& frames,
    const PoseSequence& initial_poses,
    const JointFitOptions& options) {
  JointFitCheckpoint checkpoint;
  checkpoint.state = state;
  checkpoint.initial_poses = initial_poses;
  checkpoint.observations_fingerprint = ObservationsFingerprint(frames);
  checkpoint.options = CheckpointedOptions(options);
  return checkpoint;
}

void CheckJointFitCheckpoint(const JointFitCheckpoint& checkpoint,
                             const std::string& dir,
                             const std::vector<FitObservation>& frames,
                             const PoseSequence& initial_poses,
                             const JointFitOptions& options) {
  const int num_frames = checkpoint.state.poses.num_frames();
  PINA_INPUT_CHECK(num_frames == static_cast<int>(frames.size()),
                   dir,
                   ": made for a fit of ",
                   num_frames,
                   " frames, but this one has ",
                   frames.size());
  PINA_INPUT_CHECK(
      checkpoint.observations_fingerprint == ObservationsFingerprint(frames),
      dir,
      ": made from other observed points (other depth images, masks or "
      "cleaning settings)");
  PINA_INPUT_CHECK(SamePoses(checkpoint.initial_poses, initial_poses),
                   dir,
                   ": made from other initial poses");
  // Options added after checkpoints were first written, and the value that a
  // checkpoint written without them was made with.
  const std::pair<std::string, std::string> added_options[] = {
      {"optimize_skinning", "1"}};
  const auto now = CheckpointedOptions(options);
  for (const auto& [name, value] : now) {
    std::string then = "(none)";
    for (const auto& [added, before] : added_options) {
      if (added == name) then = before;
    }
    for (const auto& [saved_name, saved_value] : checkpoint.options) {
      if (saved_name == name) then = saved_value;
    }
    PINA_INPUT_CHECK(then == value,
                     dir,
                     ": made with ",
                     name,
                     " = ",
                     then,
                     ", but this fit has ",
                     name,
                     " = ",
                     value);
  }
}

void WriteJointFitCheckpoint(const std::string& dir,
                             const JointFitCheckpoint& checkpoint) {
  const JointFitState& state = checkpoint.state;
  CHECK_EQ(checkpoint.initial_poses.num_frames(), state.poses.num_frames());
  CHECK_EQ(static_cast<int>(state.initial_errors.size()),
           state.poses.num_frames());
  CreateDirectories(dir);
  const std::string manifest_path = JointFitCheckpointManifest(dir);
  // The previous checkpoint, if readable: its generation is counted on, its
  // files are removed once the new manifest replaces it.
  int64_t generation = 1;
  std::vector<std::string> previous_files;
  if (std::filesystem::exists(manifest_path)) {
    try {
      const Manifest previous = ParseManifest(manifest_path);
      generation = previous.GetInteger("generation") + 1;
      for (const char* key : kFileKeys) {
        previous_files.push_back(previous.GetFile(key));
      }
    } catch (const InputError& error) {
      LOG(WARNING) << "replacing an unreadable checkpoint: " << error.what();
    }
  }
  const std::string name = GenerationName(generation);
  const std::map<std::string, std::string> files = {
      {"avatar", name + ".avatar"},
      {"poses", name + "_poses.npz"},
      {"initial_poses", name + "_initial_poses.npz"},
      {"history", name + "_history.npz"}};
  WriteAvatar(JoinPath(dir, files.at("avatar")), state.avatar);
  WritePoseSequence(JoinPath(dir, files.at("poses")), state.poses);
  WritePoseSequence(JoinPath(dir, files.at("initial_poses")),
                    checkpoint.initial_poses);
  WriteNpz(JoinPath(dir, files.at("history")), HistoryArrays(state));

  std::ostringstream manifest;
  manifest << kMagic << ' ' << kJointFitCheckpointVersion << '\n'
           << "generation " << generation << '\n'
           << "rounds " << state.rounds << '\n'
           << "seconds " << Exact(state.seconds) << '\n'
           << "frames " << state.poses.num_frames() << '\n';
  char fingerprint[24];
  std::snprintf(fingerprint,
                sizeof(fingerprint),
                "%016" PRIx64,
                checkpoint.observations_fingerprint);
  manifest << "observations " << fingerprint << '\n';
  for (const auto& [key, file] : files) manifest << key << ' ' << file << '\n';
  for (const auto& [option, value] : checkpoint.options) {
    manifest << "option." << option << ' ' << value << '\n';
  }
  for (const auto& [key, value] : checkpoint.info) {
    CHECK(!key.empty() && key.find_first_of(" \n") == std::string::npos)
        << "info name '" << key << "'";
    CHECK(value.find('\n') == std::string::npos) << "info " << key;
    manifest << "info." << key << ' ' << value << '\n';
  }
  manifest << "end\n";
  WriteStringAtomically(manifest_path, manifest.str());

  for (const std::string& file : previous_files) {
    std::error_code ignored;  // A leftover file is harmless.
    std::filesystem::remove(JoinPath(dir, file), ignored);
  }
}

JointFitCheckpoint ReadJointFitCheckpoint(const std::string& dir) {
  const std::string path = JointFitCheckpointManifest(dir);
  RequireFile(path, "checkpoint");
  const Manifest manifest = ParseManifest(path);
  JointFitCheckpoint checkpoint;
  JointFitState& state = checkpoint.state;
  const int64_t num_frames = manifest.GetInteger("frames");
  state.rounds = static_cast<int>(manifest.GetInteger("rounds"));
  state.seconds = manifest.GetDouble("seconds");
  PINA_INPUT_CHECK(num_frames > 0 && state.rounds >= 0 && state.seconds >= 0,
                   path,
                   ": bad frames, rounds or seconds");
  const std::string& fingerprint = manifest.Get("observations");
  char* end = nullptr;
  checkpoint.observations_fingerprint =
      std::strtoull(fingerprint.c_str(), &end, 16);
  PINA_INPUT_CHECK(fingerprint.size() == 16 && *end == '\0',
                   path,
                   ": 'observations' is not a 16-digit hex fingerprint");
  for (const auto& [key, value] : manifest.entries) {
    if (key.rfind("option.", 0) == 0) {
      checkpoint.options.emplace_back(key.substr(7), value);
    } else if (key.rfind("info.", 0) == 0) {
      checkpoint.info[key.substr(5)] = value;
    }
  }

  state.avatar = ReadAvatar(JoinPath(dir, manifest.GetFile("avatar")));
  const auto read_poses = [&](const char* key) {
    const std::string file = JoinPath(dir, manifest.GetFile(key));
    PoseSequence poses = ReadPoseSequence(file);
    PINA_INPUT_CHECK(poses.num_frames() == num_frames,
                     file,
                     ": ",
                     poses.num_frames(),
                     " frames, but ",
                     path,
                     " says ",
                     num_frames);
    return poses;
  };
  state.poses = read_poses("poses");
  checkpoint.initial_poses = read_poses("initial_poses");
  ReadHistory(JoinPath(dir, manifest.GetFile("history")),
              static_cast<int>(num_frames),
              &state);
  return checkpoint;
}

}  // namespace pina
