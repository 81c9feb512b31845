// Checkpoints of stage 2 (fit/joint_fit.h): a fit's state saved to a folder
// between rounds, so that a process that has to stop (Ctrl-C, a job
// scheduler's SIGTERM, a crash) can be continued (pina_fit --resume) and run
// the rounds the uninterrupted fit would have run: ContinueJointFit from a
// state read back is bit for bit the fit that ran through (same seed and
// thread count, no time limit reached; joint_fit_checkpoint_test).
//
// Folder layout (DIR, e.g. OUT/checkpoint; G = 000001, 000002, ... counts the
// checkpoints written to DIR):
//   checkpoint.txt        the manifest: "key value" lines (format version,
//                         generation G, rounds, seconds, frames, a
//                         fingerprint of the observations, the options, the
//                         caller's info, the names of the files below),
//                         ending with the line "end"
//   G.avatar              the state's avatar (fit/avatar.h)
//   G_poses.npz           its poses (body/motion.h's pose-sequence layout)
//   G_initial_poses.npz   the fit's initial poses (its pose prior)
//   G_history.npz         initial_errors (N, 2): mean |SDF| (m) and fraction
//                         without a root per frame; iterations (M, 5): round,
//                         stage (0 poses, 1 networks), iteration, seconds,
//                         cost per solver iteration so far
// Every file is written atomically (a temporary file, then a rename) under a
// name of its own generation, the manifest last, and only then are the
// previous generation's files removed: however the writer is stopped, DIR
// holds the previous checkpoint or the new one, never a mix. Numbers keep
// every bit (float64 arrays, 17 significant digits in the manifest).
#ifndef PINA_CERES_FIT_JOINT_FIT_CHECKPOINT_H_
#define PINA_CERES_FIT_JOINT_FIT_CHECKPOINT_H_

#include <cstdint>
#include <map>
#include <string>
#include <utility>
#include <vector>

#include "pina_ceres/body/motion.h"
#include "pina_ceres/fit/joint_fit.h"

namespace pina {

inline constexpr int kJointFitCheckpointVersion = 1;

struct JointFitCheckpoint {
  JointFitState state;
  PoseSequence initial_poses;  // The fit's (its pose prior).
  // What the state was fitted with, for CheckJointFitCheckpoint: a
  // fingerprint of the frames' points and normals, and every option that
  // changes the rounds (all but max_rounds and time_limit_seconds) as
  // (name, value) pairs.
  uint64_t observations_fingerprint = 0;
  std::vector<std::pair<std::string, std::string>> options;
  // The caller's own records (pina_fit: the body model, the fitted frames),
  // name -> value, restored as written. Names are words; values are one
  // line.
  std::map<std::string, std::string> info;
};

// A checkpoint of `state`, a fit of `frames` from `initial_poses` with
// `options`.
JointFitCheckpoint MakeJointFitCheckpoint(
    const JointFitState& state,
    const std::vector<FitObservation>& frames,
    const PoseSequence& initial_poses,
    const JointFitOptions& options);

// InputError "DIR: made ..." (one line: what differs) unless `checkpoint`
// (read from `dir`) is a fit of these frames from these initial poses with
// these options; max_rounds and time_limit_seconds may differ (a continued
// fit may run longer). An option added later (optimize_skinning) that a
// checkpoint does not list counts as the value it was made with.
void CheckJointFitCheckpoint(const JointFitCheckpoint& checkpoint,
                             const std::string& dir,
                             const std::vector<FitObservation>& frames,
                             const PoseSequence& initial_poses,
                             const JointFitOptions& options);

// Writes the layout above into `dir` (created when missing). InputError when
// a file cannot be written; the previous checkpoint then stays in place.
void WriteJointFitCheckpoint(const std::string& dir,
                             const JointFitCheckpoint& checkpoint);

// Reads the checkpoint in `dir`. InputError naming the file when there is
// none, or when a file is missing, truncated or inconsistent with the
// manifest.
JointFitCheckpoint ReadJointFitCheckpoint(const std::string& dir);

// The manifest's path in `dir` (whether a checkpoint exists there).
std::string JointFitCheckpointManifest(const std::string& dir);

}  // namespace pina

#endif  // PINA_CERES_FIT_JOINT_FIT_CHECKPOINT_H_
