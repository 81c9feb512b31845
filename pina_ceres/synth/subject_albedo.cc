// Procedural albedo of a clothed subject: body part from the skinning weights,
// then a pattern per part in canonical coordinates.
#include "pina_ceres/synth/subject_albedo.h"

#include <cmath>

#include "pina_ceres/body/skeleton.h"

namespace pina {
namespace {

const Eigen::Vector3f kSkin(0.87f, 0.67f, 0.55f);
const Eigen::Vector3f kHair(0.24f, 0.14f, 0.07f);
const Eigen::Vector3f kNavy(0.12f, 0.17f, 0.45f);
const Eigen::Vector3f kWhite(0.93f, 0.92f, 0.88f);
const Eigen::Vector3f kPrintYellow(0.96f, 0.80f, 0.15f);
const Eigen::Vector3f kPrintRed(0.80f, 0.12f, 0.10f);
const Eigen::Vector3f kTartanRed(0.66f, 0.10f, 0.12f);
const Eigen::Vector3f kTartanGreen(0.10f, 0.36f, 0.20f);
const Eigen::Vector3f kDenim(0.20f, 0.29f, 0.47f);
const Eigen::Vector3f kShoe(0.16f, 0.10f, 0.07f);
const Eigen::Vector3f kEye(0.10f, 0.08f, 0.07f);
const Eigen::Vector3f kMouth(0.72f, 0.25f, 0.25f);

// Fractional part in [0, 1).
double Fraction(double value) { return value - std::floor(value); }

bool IsOneOf(int joint, std::initializer_list<int> joints) {
  for (int j : joints) {
    if (joint == j) return true;
  }
  return false;
}

}  // namespace

std::vector<Eigen::Vector3f> SubjectAlbedo(const ClothedSubject& subject) {
  const TriangleMesh& mesh = subject.canonical_mesh();
  const Eigen::MatrixXd& weights = subject.skinning_weights();
  const GarmentGeometry& garment = subject.garment_geometry();
  const bool long_garment =
      garment.has_hem && subject.options().garment != GarmentType::kJacketHood;
  // Canonical joint positions.
  std::array<Eigen::Vector3d, kNumJoints> joints;
  for (int j = 0; j < kNumJoints; ++j) {
    const auto& bone = subject.skeleton().canonical_transforms()[j];
    joints[j] = bone.leftCols<3>() *
                    subject.skeleton().rest_joints().row(j).transpose() +
                bone.col(3);
  }
  const Eigen::Vector3d& head = joints[kHead];
  const Eigen::Vector3d& chest = joints[kSpine3];
  // The chest print's centre: on the front of the chest, a little below the
  // spine3 joint.
  const Eigen::Vector2d print_center(chest.x(), chest.y() - 0.04);

  std::vector<Eigen::Vector3f> colors(mesh.num_vertices());
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d& p = mesh.vertices[v];
    int part = 0;
    weights.row(v).maxCoeff(&part);
    Eigen::Vector3f color = kSkin;
    const bool in_hem =
        garment.has_hem && p.y() <= garment.hem_top_y &&
        p.y() >= garment.hem_y - 0.01 &&
        IsOneOf(part, {kPelvis, kLeftHip, kRightHip, kLeftKnee, kRightKnee});
    if (IsOneOf(part, {kHead, kNeck})) {
      const Eigen::Vector3d d = p - head;
      const bool hair =
          d.y() > 0.06 || (d.z() < -0.01 && d.y() > -0.06) ||
          (part == kHead && d.y() > -0.02 && std::abs(d.x()) > 0.075);
      if (hair) {
        color = kHair * static_cast<float>(
                            0.85 + 0.15 * std::sin(2 * M_PI * p.x() / 0.012));
      } else if (d.z() > 0.04 && std::abs(std::abs(d.x()) - 0.033) < 0.012 &&
                 std::abs(d.y() - 0.035) < 0.01) {
        color = kEye;
      } else if (d.z() > 0.04 && std::abs(d.x()) < 0.025 &&
                 std::abs(d.y() + 0.035) < 0.007) {
        color = kMouth;
      }
    } else if (in_hem) {
      const bool line = Fraction(p.x() / 0.05) < 0.2 ||
                        Fraction(p.y() / 0.05) < 0.2 ||
                        Fraction(p.z() / 0.05) < 0.2;
      color = line ? kTartanGreen : kTartanRed;
    } else if (IsOneOf(part,
                       {kLeftFoot, kRightFoot, kLeftAnkle, kRightAnkle})) {
      const double ankle_y =
          std::min(joints[kLeftAnkle].y(), joints[kRightAnkle].y());
      color =
          (part == kLeftAnkle || part == kRightAnkle) && p.y() > ankle_y + 0.03
              ? (long_garment ? kSkin : kDenim)
              : (p.y() < ankle_y - 0.045 ? kWhite : kShoe);
    } else if (IsOneOf(part, {kLeftHip, kRightHip, kLeftKnee, kRightKnee}) ||
               (part == kPelvis && p.y() < joints[kPelvis].y() - 0.02)) {
      color =
          long_garment
              ? kSkin
              : kDenim * static_cast<float>(
                             0.88 + 0.12 * std::sin(2 * M_PI * p.y() / 0.02));
    } else if (IsOneOf(part,
                       {kLeftElbow,
                        kRightElbow,
                        kLeftWrist,
                        kRightWrist,
                        kLeftHand,
                        kRightHand})) {
      color = kSkin;
    } else {
      // Shirt: torso, collars, upper arms.
      const double radius =
          (Eigen::Vector2d(p.x(), p.y()) - print_center).norm();
      if (p.z() > chest.z() + 0.03 && radius < 0.075) {
        color = radius < 0.055 ? kPrintYellow : kPrintRed;
      } else {
        color = Fraction(p.y() / 0.06) < 0.5 ? kNavy : kWhite;
      }
    }
    colors[v] = color;
  }
  return colors;
}

}  // namespace pina
