#include "pina_ceres/init/pose_library.h"

#include <Eigen/Geometry>
#include <cmath>

#include "pina_ceres/init/pose_prior.h"
#include "pina_ceres/util/math.h"

namespace pina {
namespace {

// Both arms lowered from the T-pose by `down` (negative: raised), then swung
// forward by `forward` (radians).
void SetArms(double down, double forward, PoseVector* pose) {
  for (const double side : {1.0, -1.0}) {
    const Eigen::AngleAxisd rotation(
        Eigen::AngleAxisd(-forward, Eigen::Vector3d::UnitX()) *
        Eigen::AngleAxisd(-side * down, Eigen::Vector3d::UnitZ()));
    const int joint = side > 0 ? kLeftShoulder : kRightShoulder;
    pose->segment<3>(3 * joint) = rotation.angle() * rotation.axis();
  }
}

void SetLeg(int hip,
            int knee,
            double hip_flexion,
            double knee_flexion,
            PoseVector* pose) {
  pose->segment<3>(3 * hip) = Eigen::Vector3d(-hip_flexion, 0, 0);
  pose->segment<3>(3 * knee) = Eigen::Vector3d(knee_flexion, 0, 0);
}

void SetSquat(double hip_flexion, double knee_flexion, PoseVector* pose) {
  SetLeg(kLeftHip, kLeftKnee, hip_flexion, knee_flexion, pose);
  SetLeg(kRightHip, kRightKnee, hip_flexion, knee_flexion, pose);
  const double ankle = -0.3 * knee_flexion;
  pose->segment<3>(3 * kLeftAnkle) = Eigen::Vector3d(ankle, 0, 0);
  pose->segment<3>(3 * kRightAnkle) = Eigen::Vector3d(ankle, 0, 0);
  pose->segment<3>(3 * kSpine1) = Eigen::Vector3d(0.25 * hip_flexion, 0, 0);
}

std::vector<LibraryPose> MakeLibrary() {
  std::vector<LibraryPose> library;
  const auto add = [&](const std::string& name, const PoseVector& pose) {
    library.push_back({name, pose});
  };
  add("natural", NaturalPose());
  add("t_pose", PoseVector::Zero());
  PoseVector pose = PoseVector::Zero();
  SetArms(-70 * kDegree, 0, &pose);
  add("arms_raised", pose);
  pose.setZero();
  SetArms(0, 80 * kDegree, &pose);
  add("arms_forward", pose);
  pose.setZero();
  SetSquat(80 * kDegree, 110 * kDegree, &pose);
  SetArms(20 * kDegree, 70 * kDegree, &pose);
  add("squat", pose);
  pose.setZero();
  SetSquat(80 * kDegree, 110 * kDegree, &pose);
  SetArms(-70 * kDegree, 0, &pose);
  add("squat_arms_raised", pose);
  for (const double side : {1.0, -1.0}) {
    pose = NaturalPose();
    const bool left = side > 0;
    SetLeg(left ? kLeftHip : kRightHip,
           left ? kLeftKnee : kRightKnee,
           70 * kDegree,
           80 * kDegree,
           &pose);
    SetLeg(left ? kRightHip : kLeftHip,
           left ? kRightKnee : kLeftKnee,
           -20 * kDegree,
           30 * kDegree,
           &pose);
    add(left ? "lunge_left" : "lunge_right", pose);
  }
  pose = NaturalPose();
  SetLeg(kLeftHip, kLeftKnee, 90 * kDegree, 90 * kDegree, &pose);
  SetLeg(kRightHip, kRightKnee, 90 * kDegree, 90 * kDegree, &pose);
  pose.segment<3>(3 * kLeftElbow) = Eigen::Vector3d(0, 40 * kDegree, 0);
  pose.segment<3>(3 * kRightElbow) = Eigen::Vector3d(0, -40 * kDegree, 0);
  add("sitting", pose);
  return library;
}

}  // namespace

const std::vector<LibraryPose>& PoseLibrary() {
  static const std::vector<LibraryPose> library = MakeLibrary();
  return library;
}

}  // namespace pina
