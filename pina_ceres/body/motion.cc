#include "pina_ceres/body/motion.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/default_body.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/math.h"

namespace pina {
namespace {

// squat_arms_up repeats its squat every kSquatArmsUpPeriod frames.
constexpr int kSquatArmsUpPeriod = 12;

// Motions whose translation is solved so that the ankles stay where they are
// in the rest pose (feet planted) instead of PelvisDrop's pelvis height.
bool PlantsFeet(const std::string& name) {
  return name == "squat_arms_up" || name == "turn_in_place";
}

void SetJoint(int joint, const Eigen::Vector3d& axis_angle, PoseVector* pose) {
  pose->segment<3>(3 * joint) = axis_angle;
}

// Arms lowered from the T-pose by `down` radians, then swung forward (towards
// +z) by `forward` radians. In the rest pose the left arm points along +x, the
// right along -x.
void SetArms(double left_down,
             double left_forward,
             double right_down,
             double right_forward,
             PoseVector* pose) {
  const auto arm = [](double down, double forward, double side) {
    const Eigen::Matrix3d rotation =
        (Eigen::AngleAxisd(-forward, Eigen::Vector3d::UnitX()) *
         Eigen::AngleAxisd(-side * down, Eigen::Vector3d::UnitZ()))
            .toRotationMatrix();
    const Eigen::AngleAxisd angle_axis(rotation);
    return Eigen::Vector3d(angle_axis.angle() * angle_axis.axis());
  };
  SetJoint(kLeftShoulder, arm(left_down, left_forward, 1.0), pose);
  SetJoint(kRightShoulder, arm(right_down, right_forward, -1.0), pose);
}

// Hip flexion (thigh forward) is a negative rotation about x; knee flexion
// positive.
void SetLeg(int hip,
            int knee,
            double hip_flexion,
            double knee_flexion,
            PoseVector* pose) {
  SetJoint(hip, Eigen::Vector3d(-hip_flexion, 0, 0), pose);
  SetJoint(knee, Eigen::Vector3d(knee_flexion, 0, 0), pose);
}

PoseVector MotionPose(const std::string& name, double phase) {
  const double s = std::sin(2.0 * M_PI * phase);
  const double bump = 0.5 - 0.5 * std::cos(2.0 * M_PI * phase);  // 0 -> 1 -> 0.
  PoseVector pose = PoseVector::Zero();
  if (name == "walk") {
    const double left = std::max(0.0, s), right = std::max(0.0, -s);
    SetLeg(kLeftHip, kLeftKnee, 25 * kDegree * s, 50 * kDegree * left, &pose);
    SetLeg(
        kRightHip, kRightKnee, -25 * kDegree * s, 50 * kDegree * right, &pose);
    SetArms(
        70 * kDegree, -20 * kDegree * s, 70 * kDegree, 20 * kDegree * s, &pose);
    SetJoint(kLeftElbow, Eigen::Vector3d(0, 20 * kDegree, 0), &pose);
    SetJoint(kRightElbow, Eigen::Vector3d(0, -20 * kDegree, 0), &pose);
    SetJoint(kSpine2, Eigen::Vector3d(0, 5 * kDegree * s, 0), &pose);
  } else if (name == "turn") {
    SetArms(60 * kDegree, 0, 60 * kDegree, 0, &pose);
    SetJoint(kSpine3, Eigen::Vector3d(0, 15 * kDegree * s, 0), &pose);
    SetJoint(kNeck, Eigen::Vector3d(0, 20 * kDegree * s, 0), &pose);
  } else if (name == "squat") {
    SetLeg(
        kLeftHip, kLeftKnee, 80 * kDegree * bump, 110 * kDegree * bump, &pose);
    SetLeg(kRightHip,
           kRightKnee,
           80 * kDegree * bump,
           110 * kDegree * bump,
           &pose);
    SetJoint(kLeftAnkle, Eigen::Vector3d(-30 * kDegree * bump, 0, 0), &pose);
    SetJoint(kRightAnkle, Eigen::Vector3d(-30 * kDegree * bump, 0, 0), &pose);
    SetJoint(kSpine1, Eigen::Vector3d(25 * kDegree * bump, 0, 0), &pose);
    SetArms(20 * kDegree,
            70 * kDegree * bump,
            20 * kDegree,
            70 * kDegree * bump,
            &pose);
  } else if (name == "arm_raise") {
    // From arms down (80 degrees below horizontal) to 60 degrees above.
    const double down = (80 - 140 * bump) * kDegree;
    SetArms(down, 0, down, 0, &pose);
  } else if (name == "reach") {
    SetArms(70 * kDegree - 80 * kDegree * bump,
            80 * kDegree * bump,
            70 * kDegree,
            0,
            &pose);
    SetJoint(
        kLeftElbow, Eigen::Vector3d(0, 60 * kDegree * (1 - bump), 0), &pose);
    SetJoint(kSpine2,
             Eigen::Vector3d(15 * kDegree * bump, -15 * kDegree * bump, 0),
             &pose);
  } else if (name == "twist") {
    SetArms(45 * kDegree, 30 * kDegree, 45 * kDegree, 30 * kDegree, &pose);
    SetJoint(kLeftElbow, Eigen::Vector3d(0, 70 * kDegree, 0), &pose);
    SetJoint(kRightElbow, Eigen::Vector3d(0, -70 * kDegree, 0), &pose);
    for (int joint : {kSpine1, kSpine2, kSpine3}) {
      SetJoint(joint, Eigen::Vector3d(0, 15 * kDegree * s, 0), &pose);
    }
  } else if (name == "squat_arms_up") {
    // A deep overhead squat: thighs just above horizontal (hips 85 degrees),
    // knees bent 110 degrees, the shins leaning 25 degrees forward and the
    // ankles flexed by as much, so the feet stay flat on the floor; the
    // spine bends 30 degrees forward and the arms, raised in a V 15 degrees
    // from vertical, swing back by as much, so they keep pointing up past the
    // head.
    SetLeg(
        kLeftHip, kLeftKnee, 85 * kDegree * bump, 110 * kDegree * bump, &pose);
    SetLeg(kRightHip,
           kRightKnee,
           85 * kDegree * bump,
           110 * kDegree * bump,
           &pose);
    SetJoint(kLeftAnkle, Eigen::Vector3d(-25 * kDegree * bump, 0, 0), &pose);
    SetJoint(kRightAnkle, Eigen::Vector3d(-25 * kDegree * bump, 0, 0), &pose);
    SetJoint(kSpine1, Eigen::Vector3d(20 * kDegree * bump, 0, 0), &pose);
    SetJoint(kSpine2, Eigen::Vector3d(10 * kDegree * bump, 0, 0), &pose);
    SetArms(-75 * kDegree,
            30 * kDegree * bump,
            -75 * kDegree,
            30 * kDegree * bump,
            &pose);
    SetJoint(kLeftElbow, Eigen::Vector3d(0, 10 * kDegree, 0), &pose);
    SetJoint(kRightElbow, Eigen::Vector3d(0, -10 * kDegree, 0), &pose);
  } else if (name == "turn_in_place") {
    // Standing still (the root turn comes from turn_degrees) with the arms
    // hanging and swinging a little, and the head looking around.
    SetArms(70 * kDegree + 5 * kDegree * s,
            15 * kDegree * s,
            70 * kDegree - 5 * kDegree * s,
            -15 * kDegree * s,
            &pose);
    SetJoint(kLeftElbow, Eigen::Vector3d(0, 20 * kDegree * bump, 0), &pose);
    SetJoint(kRightElbow, Eigen::Vector3d(0, -20 * kDegree * bump, 0), &pose);
    SetJoint(kNeck, Eigen::Vector3d(0, 10 * kDegree * s, 0), &pose);
  } else {
    std::string names;
    for (const std::string& known : ProceduralMotionNames())
      names += " " + known;
    throw InputError(
        StrCat("unknown motion '", name, "'; expected one of:", names));
  }
  return pose;
}

// Downward shift of the pelvis (metres) so that bent legs keep the feet on the
// ground.
double PelvisDrop(const std::string& name, double phase) {
  const double bump = 0.5 - 0.5 * std::cos(2.0 * M_PI * phase);
  if (name == "squat") return 0.30 * bump;
  if (name == "walk") return 0.02 * std::abs(std::sin(2.0 * M_PI * phase));
  return 0.0;
}

// Translation that keeps the midpoint of the ankles of the default body where
// it is in the rest pose (before the root's yaw, which turns the body about the
// pelvis like every other motion), so planted feet neither sink nor slide:
// the mean of the two ankle offsets from FK of `pose` without its root
// rotation, rotated by that root rotation.
Eigen::Vector3d PlantedFeetTranslation(const PoseVector& pose) {
  static const RestJoints rest = DefaultBodyRestJoints();
  constexpr std::array<int, 2> kAnkles = {kLeftAnkle, kRightAnkle};
  PoseVector body_pose = pose;
  body_pose.head<3>().setZero();
  BoneTransforms<double> bones;
  const Eigen::Vector3d zero = Eigen::Vector3d::Zero();
  ComputeBoneTransforms(
      kSmplParents, rest, body_pose.data(), zero.data(), &bones);
  Eigen::Vector3d offset = Eigen::Vector3d::Zero();
  for (int ankle : kAnkles) {
    const Eigen::Vector3d joint = rest.row(ankle).transpose();
    offset +=
        0.5 *
        (joint - (bones[ankle].leftCols<3>() * joint + bones[ankle].col(3)));
  }
  return AxisAngleToRotation(pose.data()) * offset;
}

}  // namespace

const std::vector<std::string>& ProceduralMotionNames() {
  static const std::vector<std::string> names = {"walk",
                                                 "turn",
                                                 "squat",
                                                 "arm_raise",
                                                 "reach",
                                                 "twist",
                                                 "squat_arms_up",
                                                 "turn_in_place"};
  return names;
}

const std::vector<std::string>& TrainingMotionNames() {
  static const std::vector<std::string> names = {"walk", "turn"};
  return names;
}

const std::vector<std::string>& TestMotionNames() {
  static const std::vector<std::string> names = {
      "squat", "arm_raise", "reach", "twist"};
  return names;
}

const std::vector<std::string>& PoseInitMotionNames() {
  static const std::vector<std::string> names = {"squat_arms_up",
                                                 "turn_in_place"};
  return names;
}

Eigen::Vector3d EulerXYZToAxisAngle(double rx, double ry, double rz) {
  const Eigen::AngleAxisd angle_axis(
      Eigen::AngleAxisd(rx, Eigen::Vector3d::UnitX()) *
      Eigen::AngleAxisd(ry, Eigen::Vector3d::UnitY()) *
      Eigen::AngleAxisd(rz, Eigen::Vector3d::UnitZ()));
  return angle_axis.angle() * angle_axis.axis();
}

PoseSequence MakeProceduralMotion(const std::string& name,
                                  int num_frames,
                                  double turn_degrees) {
  PINA_INPUT_CHECK(num_frames > 0,
                   "motion '",
                   name,
                   "': need at least one frame, got ",
                   num_frames);
  PoseSequence sequence;
  for (int frame = 0; frame < num_frames; ++frame) {
    const double phase = name == "squat_arms_up"
                             ? static_cast<double>(frame % kSquatArmsUpPeriod) /
                                   kSquatArmsUpPeriod
                             : static_cast<double>(frame) / num_frames;
    PoseVector pose = MotionPose(name, phase);
    const double yaw = num_frames > 1
                           ? turn_degrees * kDegree * frame / (num_frames - 1)
                           : 0.0;
    pose.head<3>() = Eigen::Vector3d(0, yaw, 0);
    sequence.poses.push_back(pose);
    sequence.translations.push_back(
        PlantsFeet(name) ? PlantedFeetTranslation(pose)
                         : Eigen::Vector3d(0, -PelvisDrop(name, phase), 0));
  }
  return sequence;
}

bool IsPoseSequenceFile(const std::string& motion) {
  const std::string suffix = ".npz";
  return motion.size() >= suffix.size() &&
         motion.compare(motion.size() - suffix.size(), suffix.size(), suffix) ==
             0;
}

PoseSequence LoadMotion(const std::string& motion,
                        int num_frames,
                        int default_num_frames,
                        double turn_degrees) {
  CHECK_GE(num_frames, 0);
  CHECK_GT(default_num_frames, 0);
  if (IsPoseSequenceFile(motion)) {
    PoseSequence sequence = ReadPoseSequence(motion);
    PINA_INPUT_CHECK(num_frames <= sequence.num_frames(),
                     motion,
                     ": --num_frames=",
                     num_frames,
                     " but the sequence has ",
                     sequence.num_frames(),
                     " frames");
    if (num_frames > 0) {
      sequence.poses.resize(num_frames);
      sequence.translations.resize(num_frames);
    }
    return sequence;
  }
  const std::vector<std::string>& names = ProceduralMotionNames();
  if (std::find(names.begin(), names.end(), motion) == names.end()) {
    std::string list;
    for (const std::string& name : names) list += " " + name;
    PINA_INPUT_CHECK(false,
                     "--motion: unknown motion '",
                     motion,
                     "'; expected a pose-sequence .npz or one of:",
                     list);
  }
  return MakeProceduralMotion(
      motion, num_frames > 0 ? num_frames : default_num_frames, turn_degrees);
}

PoseSequence ReadPoseSequence(const std::string& path) {
  RequireFile(path, "pose sequence file");
  const NpzArchive arrays = ReadNpz(path);
  PINA_INPUT_CHECK(
      arrays.count("poses") > 0, path, ": missing array 'poses' (N, 72)");
  const NpyArray& poses = arrays.at("poses");
  PINA_INPUT_CHECK(poses.shape.size() == 2 && poses.shape[0] > 0 &&
                       (poses.shape[1] == 72 || poses.shape[1] == 156),
                   path,
                   ": array 'poses' has shape ",
                   poses.ShapeString(),
                   " but expected (N, 72) or AMASS (N, 156) with N > 0");
  const int64_t num_frames = poses.shape[0];
  const NpyArray& trans = RequireArray(
      arrays, path, "trans", {num_frames, 3}, "(N, 3) with N = poses rows");
  RequireFiniteValues(poses, path, "poses");
  RequireFiniteValues(trans, path, "trans");

  PoseSequence sequence;
  const int64_t stride = poses.shape[1];
  // AMASS (SMPL-H): root + 21 body joints; SMPL's hand joints 22 and 23 stay
  // zero (SMPL-H's values after them are finger joints).
  constexpr int kAmassBodyParameters = 3 * 22;
  const int num_used =
      stride == 156 ? kAmassBodyParameters : kNumPoseParameters;
  for (int64_t frame = 0; frame < num_frames; ++frame) {
    PoseVector pose = PoseVector::Zero();
    for (int k = 0; k < num_used; ++k)
      pose[k] = poses.values[frame * stride + k];
    sequence.poses.push_back(pose);
    sequence.translations.emplace_back(trans.values[3 * frame],
                                       trans.values[3 * frame + 1],
                                       trans.values[3 * frame + 2]);
  }
  if (arrays.count("betas") > 0) {
    const NpyArray& betas = arrays.at("betas");
    PINA_INPUT_CHECK(betas.shape.size() == 1 ||
                         (betas.shape.size() == 2 && betas.shape[0] == 1),
                     path,
                     ": array 'betas' has shape ",
                     betas.ShapeString(),
                     " but expected (B,) or (1, B)");
    RequireFiniteValues(betas, path, "betas");
    sequence.betas = Eigen::Map<const Eigen::VectorXd>(
        betas.values.data(), static_cast<int>(betas.values.size()));
  }
  return sequence;
}

void WritePoseSequence(const std::string& path, const PoseSequence& sequence) {
  CHECK_EQ(sequence.poses.size(), sequence.translations.size());
  const int64_t num_frames = sequence.num_frames();
  NpzArchive arrays;
  NpyArray& poses = arrays["poses"];
  poses.shape = {num_frames, kNumPoseParameters};
  NpyArray& trans = arrays["trans"];
  trans.shape = {num_frames, 3};
  for (int64_t frame = 0; frame < num_frames; ++frame) {
    for (int k = 0; k < kNumPoseParameters; ++k) {
      poses.values.push_back(sequence.poses[frame][k]);
    }
    for (int k = 0; k < 3; ++k)
      trans.values.push_back(sequence.translations[frame][k]);
  }
  NpyArray& betas = arrays["betas"];
  betas.shape = {static_cast<int64_t>(sequence.betas.size())};
  betas.values.assign(sequence.betas.data(),
                      sequence.betas.data() + sequence.betas.size());
  WriteNpz(path, arrays);
}

}  // namespace pina
