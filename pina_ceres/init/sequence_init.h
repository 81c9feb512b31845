// Pose initialisation of a whole sequence on disk, shared by pina_init and
// pina_fit (which runs it when no initial poses are given): every frame loaded
// as a FrameObservation, the fit, and the initial-poses file.
#ifndef PINA_CERES_INIT_SEQUENCE_INIT_H_
#define PINA_CERES_INIT_SEQUENCE_INIT_H_

#include <Eigen/Geometry>
#include <string>
#include <vector>

#include "pina_ceres/data/sequence.h"
#include "pina_ceres/init/body_fitter.h"

namespace pina {

// Every selected frame's depth (and mask) back-projected, at most
// `max_points` points each, in the world frame; with `keypoints_dir` not
// empty, each frame's OpenPose file <depth stem>_keypoints.json too. Frames
// load in parallel; InputError naming the file for a bad or empty frame.
std::vector<FrameObservation> LoadFrameObservations(
    const Sequence& sequence,
    const Eigen::Isometry3d& cam_from_world,
    int max_points,
    const std::string& keypoints_dir);

// A poses file: poses (N, 72), trans (N, 3), betas (B,) as read by
// ReadPoseSequence, plus valid (N,) uint8 and `error_name` (N,) metres (how
// well each frame is explained). Atomic.
void WritePosesWithValidity(const std::string& path,
                            const PoseSequence& poses,
                            const std::vector<bool>& valid,
                            const std::string& error_name,
                            const std::vector<double>& errors);
// The initial-poses file of a body fit (error: fit_rms).
void WriteInitPoses(const std::string& path, const BodyFitResult& result);

// Per selected frame, the `valid` entry of the sequence's initial-poses file
// (all true when the file has no such array, e.g. poses not from pina_init, or
// when the sequence has no file). Like the poses, the array has one entry per
// selected frame or per depth image; InputError otherwise.
std::vector<bool> ReadInitPosesValidity(const Sequence& sequence);

}  // namespace pina

#endif  // PINA_CERES_INIT_SEQUENCE_INIT_H_
