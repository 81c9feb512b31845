// Body motions on the 24-joint skeleton: a small library of procedural motions
// (for the shipped sample, tests and synthetic benchmarks) and pose-sequence
// files.
//
// Pose-sequence .npz layout (the --init_poses file and ground-truth poses):
//   poses (N, 72) axis-angle, SMPL joint order; trans (N, 3) metres; betas
//   (B,).
// AMASS files (SMPL-H, poses (N, 156) = 52 joints: root, 21 body joints, then
// 30 finger joints) are accepted too: the root and the 21 body joints (the
// first 66 values) become SMPL joints 0..21, and SMPL's hand joints 22 and 23
// (which SMPL-H replaces by the fingers) are set to zero.
#ifndef PINA_CERES_BODY_MOTION_H_
#define PINA_CERES_BODY_MOTION_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pina_ceres/body/skeleton.h"

namespace pina {

struct PoseSequence {
  std::vector<PoseVector> poses;
  std::vector<Eigen::Vector3d> translations;
  Eigen::VectorXd
      betas;  // Shape coefficients shared by all frames (may be empty).

  int num_frames() const { return static_cast<int>(poses.size()); }
};

// Names accepted by MakeProceduralMotion: walk, turn, squat, arm_raise, reach,
// twist, squat_arms_up, turn_in_place.
const std::vector<std::string>& ProceduralMotionNames();
// The split used by synthetic benchmarks: avatars are trained on the training
// motions (walk, turn) and animated with the unseen test motions (squat,
// arm_raise, reach, twist). The motions made for pose-initialisation scenarios
// (squat_arms_up, turn_in_place) are in neither. The three lists are disjoint
// and together are ProceduralMotionNames().
const std::vector<std::string>& TrainingMotionNames();
const std::vector<std::string>& TestMotionNames();
const std::vector<std::string>& PoseInitMotionNames();

// `num_frames` poses of the named motion, one full cycle over the sequence
// (squat_arms_up: one squat every 12 frames, repeated), with the body rotating
// about the vertical axis by `turn_degrees` in total, linearly from 0 at the
// first frame to turn_degrees at the last (so a fixed camera sees it from
// several sides; 360 over 30 frames is a full circle in steps of 360/29 = 12.4
// degrees whose last frame faces like the first). Translations keep the feet
// near the rest pose's floor (the soles at y = -1.19 for the default body):
// squat_arms_up and turn_in_place keep the default body's ankles exactly at
// their rest height and place (feet planted; the pelvis moves down and back in
// the squat), the other motions lower the pelvis by a designed amount. Throws
// InputError for an unknown name.
//   squat_arms_up: from standing to a deep squat (hips 85 degrees, knees 110,
//     feet flat) and back, arms raised overhead throughout.
//   turn_in_place: standing, arms hanging and swinging a little, head looking
//     around; the turn itself is turn_degrees.
PoseSequence MakeProceduralMotion(const std::string& name,
                                  int num_frames,
                                  double turn_degrees = 0.0);

// Axis-angle (3 values) of the rotation R_x(rx) * R_y(ry) * R_z(rz), angles in
// radians.
Eigen::Vector3d EulerXYZToAxisAngle(double rx, double ry, double rz);

// A motion as the tools take it (--motion): a pose-sequence .npz (a name that
// IsPoseSequenceFile) cut to its first `num_frames` frames (0 = all; more than
// it has is an InputError naming the file), or a procedural motion of
// `num_frames` frames (0 = default_num_frames) turning by `turn_degrees`. An
// unknown motion name is an InputError listing the procedural names.
PoseSequence LoadMotion(const std::string& motion,
                        int num_frames,
                        int default_num_frames,
                        double turn_degrees = 0.0);
// Whether `motion` names a pose-sequence file (ends with ".npz").
bool IsPoseSequenceFile(const std::string& motion);

// Reads/writes the layout above. Reading checks shapes, finite values and N > 0
// and throws InputError naming the file and the array.
PoseSequence ReadPoseSequence(const std::string& path);
void WritePoseSequence(const std::string& path, const PoseSequence& sequence);

}  // namespace pina

#endif  // PINA_CERES_BODY_MOTION_H_
