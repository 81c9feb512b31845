// Construction of the default body: part SDFs on the designed skeleton,
// iso-surface extraction, skinning weights, joint regressor and shape
// directions.
#include "pina_ceres/body/default_body.h"

#include <glog/logging.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <functional>
#include <vector>

#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/util/parallel.h"

namespace pina {

const std::array<const char*, kNumDefaultBodyBetas> kDefaultBodyBetaNames = {
    "height",
    "leg_length",
    "arm_length",
    "torso_length",
    "shoulder_width",
    "hip_width",
    "belly",
    "arm_girth",
    "leg_girth",
    "head_size"};

namespace {

using Eigen::Vector3d;

// Left joints (x > 0) and their right mirror images.
constexpr std::array<int, 9> kLeftJoints = {1, 4, 7, 10, 13, 16, 18, 20, 22};
constexpr std::array<int, 9> kRightJoints = {2, 5, 8, 11, 14, 17, 19, 21, 23};

Vector3d Mirror(const Vector3d& p) { return Vector3d(-p.x(), p.y(), p.z()); }

// +1 for left joints, -1 for right joints, 0 on the midline.
double Side(int joint) {
  for (int j : kLeftJoints) {
    if (j == joint) return 1.0;
  }
  for (int j : kRightJoints) {
    if (j == joint) return -1.0;
  }
  return 0.0;
}

// Leaf bones end at designed points (top of the head, toe tips, finger tips).
const Vector3d kHeadTop(0.0, 0.545, 0.02);
const Vector3d kLeftToeTip(0.115, -1.175, 0.185);
const Vector3d kLeftFingerTip(0.905, 0.21, -0.035);

// The bone of joint i is the segment from joint i to its end: the designated
// child for joints with several children (pelvis -> spine1, spine3 -> neck),
// the only child otherwise, and a designed point for the leaves (-1 here).
int BoneEndJoint(int i) {
  if (i == 0) return 3;
  if (i == 9) return 12;
  for (int child = 0; child < kNumJoints; ++child) {
    if (kSmplParents[child] == i) return child;
  }
  return -1;
}

Vector3d BoneEnd(const RestJoints& joints, int i) {
  const int end_joint = BoneEndJoint(i);
  if (end_joint >= 0) return joints.row(end_joint).transpose();
  switch (i) {
    case 15:
      return kHeadTop;
    case 10:
      return kLeftToeTip;
    case 11:
      return Mirror(kLeftToeTip);
    case 22:
      return kLeftFingerTip;
    case 23:
      return Mirror(kLeftFingerTip);
    default:
      LOG(FATAL) << "joint " << i << " has no bone end";
  }
  return Vector3d::Zero();
}

// Position of p along segment [a, b] in [0, 1].
double SegmentParameter(const Vector3d& p,
                        const Vector3d& a,
                        const Vector3d& b) {
  const Vector3d ab = b - a;
  return std::clamp(
      (p - a).dot(ab) / std::max(ab.squaredNorm(), 1e-12), 0.0, 1.0);
}

// A body part: a tapered capsule (a -> b, radii ra -> rb) or an axis-aligned
// ellipsoid (center a, radii r), skinned to `joint`.
struct Part {
  int joint;
  bool is_ellipsoid;
  Vector3d a, b;
  double ra, rb;
  Vector3d radii;

  double Distance(const Vector3d& p) const {
    if (is_ellipsoid) {
      // Standard first-order ellipsoid distance estimate (exact on the
      // surface).
      const Vector3d q = p - a;
      const double k0 = q.cwiseQuotient(radii).norm();
      const double k1 = q.cwiseQuotient(radii.cwiseProduct(radii)).norm();
      if (k1 < 1e-12) return -radii.minCoeff();
      return k0 * (k0 - 1.0) / k1;
    }
    const double t = SegmentParameter(p, a, b);
    return (p - (a + t * (b - a))).norm() - (ra + t * (rb - ra));
  }
};

Part Capsule(
    int joint, const Vector3d& a, const Vector3d& b, double ra, double rb) {
  return Part{joint, false, a, b, ra, rb, Vector3d::Zero()};
}
Part Ellipsoid(int joint, const Vector3d& center, const Vector3d& radii) {
  return Part{joint, true, center, Vector3d::Zero(), 0.0, 0.0, radii};
}

std::vector<Part> BodyParts(const RestJoints& joints) {
  auto J = [&](int i) -> Vector3d { return joints.row(i).transpose(); };
  std::vector<Part> parts;
  // Torso stack first: tall, overlapping ellipsoids blended with a wide radius
  // (see kTorsoBlendScale) so the trunk has no waist bands.
  parts.push_back(
      Ellipsoid(0, Vector3d(0.0, -0.225, 0.0), Vector3d(0.162, 0.125, 0.108)));
  parts.push_back(
      Ellipsoid(3, Vector3d(0.0, -0.1, 0.015), Vector3d(0.14, 0.14, 0.098)));
  parts.push_back(
      Ellipsoid(6, Vector3d(0.0, 0.02, 0.01), Vector3d(0.142, 0.14, 0.097)));
  parts.push_back(
      Ellipsoid(9, Vector3d(0.0, 0.145, 0.005), Vector3d(0.158, 0.13, 0.10)));
  // Neck and head (skull, jaw, nose).
  parts.push_back(Capsule(
      12, Vector3d(0.0, 0.26, -0.01), Vector3d(0.0, 0.40, 0.005), 0.056, 0.05));
  parts.push_back(
      Ellipsoid(15, Vector3d(0.0, 0.45, 0.015), Vector3d(0.077, 0.097, 0.092)));
  parts.push_back(
      Ellipsoid(15, Vector3d(0.0, 0.405, 0.045), Vector3d(0.056, 0.052, 0.06)));
  parts.push_back(
      Ellipsoid(15, Vector3d(0.0, 0.44, 0.108), Vector3d(0.013, 0.022, 0.018)));
  // One side; mirrored below.
  std::vector<Part> left;
  left.push_back(Capsule(13,
                         Vector3d(0.04, 0.225, -0.015),
                         J(16) + Vector3d(-0.02, 0.0, 0.0),
                         0.058,
                         0.056));
  left.push_back(Capsule(16, J(16), J(18), 0.058, 0.045));
  left.push_back(Capsule(18, J(18), J(20), 0.043, 0.032));
  left.push_back(Ellipsoid(
      20, Vector3d(0.765, 0.215, -0.032), Vector3d(0.055, 0.022, 0.045)));
  left.push_back(Ellipsoid(
      22, Vector3d(0.852, 0.21, -0.035), Vector3d(0.058, 0.017, 0.04)));
  left.push_back(Capsule(22,
                         Vector3d(0.745, 0.205, 0.012),
                         Vector3d(0.8, 0.2, 0.05),
                         0.016,
                         0.013));
  left.push_back(
      Capsule(1, J(1) + Vector3d(0.005, 0.02, 0.0), J(4), 0.09, 0.056));
  left.push_back(Capsule(4, J(4), J(7), 0.054, 0.038));
  left.push_back(
      Ellipsoid(4, Vector3d(0.1, -0.83, -0.025), Vector3d(0.048, 0.11, 0.05)));
  left.push_back(Ellipsoid(
      7, Vector3d(0.1, -1.148, 0.025), Vector3d(0.043, 0.045, 0.105)));
  left.push_back(Ellipsoid(
      10, Vector3d(0.113, -1.168, 0.14), Vector3d(0.044, 0.026, 0.05)));
  for (const Part& part : left) {
    parts.push_back(part);
    Part mirrored = part;
    // Right joint = left joint + 1 in SMPL's order.
    mirrored.joint = part.joint + 1;
    mirrored.a = Mirror(part.a);
    mirrored.b = Mirror(part.b);
    parts.push_back(mirrored);
  }
  return parts;
}

// BodyParts() starts with the torso stack, blended more widely than the limbs.
constexpr size_t kNumTorsoParts = 4;
constexpr double kTorsoBlendScale = 2.5;
// The joint regressor matches shape displacements in centimetres with this
// penalty (cm^2): it keeps the joints within about 0.5 mm of their designed
// motion where the mesh around them allows it, while spreading the regressor
// over enough vertices (about 100 effective vertices at the hips, against 10
// with a penalty of 1e-3).
constexpr double kShapeFeatureUnit = 0.01;
constexpr double kShapeFeatureSoftness = 1e-2;

// The spine chain pelvis -> spine1 -> spine2 -> spine3; the bone of each spans
// from its joint up to the next joint (spine3's up to the neck).
constexpr std::array<int, 4> kSpineChain = {0, 3, 6, 9};
constexpr double kSpineBlendHalfWidth = 0.025;

// Smooth step from 0 (u <= -1) to 1 (u >= 1).
double SmoothStep(double u) {
  const double s = std::clamp(0.5 * (u + 1.0), 0.0, 1.0);
  return s * s * (3.0 - 2.0 * s);
}

// Partition of unity over kSpineChain by height: bone i owns heights between
// its joint and the next one (the pelvis everything below spine1, spine3
// everything above its joint), blended over +-kSpineBlendHalfWidth around the
// joints.
std::array<double, kSpineChain.size()> SpineWeights(const RestJoints& joints,
                                                    double y) {
  std::array<double, kSpineChain.size()> weights;
  double below = 0.0;  // Weight of the bones below the current one.
  for (size_t s = 0; s < kSpineChain.size(); ++s) {
    const double above_start =
        s + 1 < kSpineChain.size()
            ? SmoothStep((y - joints(kSpineChain[s + 1], 1)) /
                         kSpineBlendHalfWidth)
            : 1.0;
    // Weight of this bone and everything above its start minus what belongs
    // further up.
    weights[s] =
        s + 1 < kSpineChain.size() ? 1.0 - below - above_start : 1.0 - below;
    below += weights[s];
  }
  return weights;
}

// Marching tetrahedra emits sub-millimetre sliver triangles where the surface
// passes close to a lattice point, and any non-affine shape displacement flips
// them. Moving every vertex towards the centroid of its neighbours within its
// tangent plane evens the triangles out without moving the surface (pushing
// lattice samples away from zero instead leaves bumps).
constexpr int kRelaxIterations = 5;

void RelaxTangentially(int iterations, TriangleMesh* mesh) {
  const std::vector<std::vector<int>> neighbours = VertexNeighbours(*mesh);
  const int num_vertices = mesh->num_vertices();
  std::vector<Vector3d> normals(num_vertices), moved(num_vertices);
  for (int iteration = 0; iteration < iterations; ++iteration) {
    std::fill(normals.begin(), normals.end(), Vector3d::Zero());
    for (const Eigen::Vector3i& face : mesh->faces) {
      const Vector3d area_normal =
          (mesh->vertices[face[1]] - mesh->vertices[face[0]])
              .cross(mesh->vertices[face[2]] - mesh->vertices[face[0]]);
      for (int c = 0; c < 3; ++c) normals[face[c]] += area_normal;
    }
    ParallelFor(0, num_vertices, [&](int64_t v) {
      const Vector3d& p = mesh->vertices[v];
      moved[v] = p;
      if (neighbours[v].empty() || normals[v].squaredNorm() == 0.0) return;
      Vector3d centroid = Vector3d::Zero();
      for (int n : neighbours[v]) centroid += mesh->vertices[n];
      centroid /= static_cast<double>(neighbours[v].size());
      const Vector3d normal = normals[v].normalized();
      const Vector3d step = centroid - p;
      moved[v] = p + 0.5 * (step - step.dot(normal) * normal);
    });
    mesh->vertices.swap(moved);
  }
}

// Polynomial smooth minimum with blend radius k.
double SmoothMin(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - 0.25 * h * h * k;
}

// Solves A x = b for symmetric positive definite A by Cholesky. Plain loops: at
// this size Eigen's LDLT goes through the blocked matrix-vector kernels, whose
// AVX-512 reductions trip GCC 12's -Wmaybe-uninitialized.
template <int kDim>
Eigen::Matrix<double, kDim, 1> SolveSymmetricPositiveDefinite(
    Eigen::Matrix<double, kDim, kDim> a, Eigen::Matrix<double, kDim, 1> b) {
  for (int j = 0; j < kDim; ++j) {
    double diagonal = a(j, j);
    for (int k = 0; k < j; ++k) diagonal -= a(j, k) * a(j, k);
    CHECK_GT(diagonal, 0.0);
    a(j, j) = std::sqrt(diagonal);
    for (int i = j + 1; i < kDim; ++i) {
      double value = a(i, j);
      for (int k = 0; k < j; ++k) value -= a(i, k) * a(j, k);
      a(i, j) = value / a(j, j);
    }
  }
  for (int i = 0; i < kDim; ++i) {  // L y = b.
    for (int k = 0; k < i; ++k) b[i] -= a(i, k) * b[k];
    b[i] /= a(i, i);
  }
  for (int i = kDim - 1; i >= 0; --i) {  // L^T x = y.
    for (int k = i + 1; k < kDim; ++k) b[i] -= a(k, i) * b[k];
    b[i] /= a(i, i);
  }
  return b;
}

// Convex weights w over the items of `features` close to `prior` (minimum KL
// divergence) such that the weighted mean of every feature is zero: exactly for
// the first `num_exact` features, and for the others as far as a penalty allows
// (mean = -softness * lambda), so a target on the edge of what the items offer
// still gives a well-defined, spread-out answer. The solution is the
// exponential tilting w_i ~ prior_i exp(lambda . f_i), lambda by Newton on the
// convex dual
//   log sum_i prior_i exp(lambda . f_i) + softness / 2 |lambda_soft|^2.
template <int kDim>
std::vector<double> ConvexWeightsWithMeans(
    const std::vector<Eigen::Matrix<double, kDim, 1>>& features,
    const std::vector<double>& prior,
    int num_exact,
    double softness) {
  using Vector = Eigen::Matrix<double, kDim, 1>;
  using Matrix = Eigen::Matrix<double, kDim, kDim>;
  const int n = static_cast<int>(features.size());
  Vector penalty = Vector::Constant(softness);
  // Only keeps the Hessian invertible.
  penalty.head(num_exact).setConstant(1e-12);
  std::vector<double> weights(n);
  auto evaluate = [&](const Vector& l, Vector* gradient, Matrix* hessian) {
    double max_exponent = -1e300;
    for (int i = 0; i < n; ++i)
      max_exponent = std::max(max_exponent, l.dot(features[i]));
    double sum = 0.0;
    for (int i = 0; i < n; ++i) {
      weights[i] = prior[i] * std::exp(l.dot(features[i]) - max_exponent);
      sum += weights[i];
    }
    Vector mean = Vector::Zero();
    Matrix second = Matrix::Zero();
    for (int i = 0; i < n; ++i) {
      weights[i] /= sum;
      mean += weights[i] * features[i];
      if (hessian)
        second.noalias() += weights[i] * features[i] * features[i].transpose();
    }
    if (gradient) *gradient = mean + penalty.cwiseProduct(l);
    if (hessian) {
      *hessian = second - mean * mean.transpose();
      hessian->diagonal() += penalty;
    }
    return std::log(sum) + max_exponent + 0.5 * l.dot(penalty.cwiseProduct(l));
  };
  Vector lambda = Vector::Zero();
  Vector gradient;
  Matrix hessian;
  double value = evaluate(lambda, &gradient, &hessian);
  for (int iteration = 0; iteration < 200 && gradient.norm() > 1e-10;
       ++iteration) {
    const Vector step = -SolveSymmetricPositiveDefinite(hessian, gradient);
    double scale = 1.0;
    for (; scale > 1e-8; scale *= 0.5) {
      const double candidate =
          evaluate(lambda + scale * step, nullptr, nullptr);
      if (candidate <= value + 1e-4 * scale * gradient.dot(step)) break;
    }
    lambda += scale * step;
    value = evaluate(lambda, &gradient, &hessian);
  }
  CHECK_LT(gradient.head(num_exact).norm(), 1e-6)
      << "target outside the convex hull of the items near it";
  return weights;
}

// Per-vertex displacement of one shape coefficient at beta = 1: designed joint
// and bone-end displacements interpolated along each bone (so limbs stretch and
// everything distal moves rigidly), plus a per-bone extra field (girth, width),
// blended by the skinning weights.
struct ShapeDesign {
  std::array<Vector3d, kNumJoints> joint_offset;
  // For bones ending at a leaf point.
  std::array<Vector3d, kNumJoints> leaf_end_offset;
  std::function<Vector3d(
      int bone, const Vector3d& v, const Vector3d& closest_on_bone)>
      extra;
  // Optional rework of the skinned displacement by position. Needed at the
  // crotch: the left and right thigh weights meet in a crease a couple of
  // centimetres wide, so blending opposite per-bone fields there gives
  // gradients that fold the mesh at beta = +-2.
  std::function<Vector3d(const Vector3d& v, const Vector3d& skinned)> adjust;
  ShapeDesign() {
    joint_offset.fill(Vector3d::Zero());
    leaf_end_offset.fill(Vector3d::Zero());
  }
};

// Radial unit vector from the bone axis (zero on the axis).
Vector3d Radial(const Vector3d& v, const Vector3d& closest) {
  const Vector3d r = v - closest;
  const double norm = r.norm();
  return norm > 1e-6 ? Vector3d(r / norm) : Vector3d::Zero();
}

// 1 at and above the crotch (down to 14 cm below the hip joints), 0 from 31 cm
// below them (mid thigh, where the thighs no longer touch), smooth in between.
double CrotchZone(double hip_y, double y) {
  return SmoothStep((y - (hip_y - 0.225)) / 0.085);
}

std::vector<ShapeDesign> ShapeDesigns(const RestJoints& joints) {
  auto J = [&](int i) -> Vector3d { return joints.row(i).transpose(); };
  std::vector<ShapeDesign> designs(kNumDefaultBodyBetas);
  // 0 height: handled as a uniform scale (affine, so the regressed joints
  // follow exactly).
  // 1 leg_length.
  {
    const double length = 0.035;
    ShapeDesign& d = designs[1];
    for (int side = 0; side < 2; ++side) {
      d.joint_offset[4 + side] = Vector3d(0, -0.5 * length, 0);
      for (int j : {7 + side, 10 + side})
        d.joint_offset[j] = Vector3d(0, -length, 0);
      d.leaf_end_offset[10 + side] = Vector3d(0, -length, 0);
    }
  }
  // 2 arm_length.
  {
    const double length = 0.025;
    ShapeDesign& d = designs[2];
    for (int side = 0; side < 2; ++side) {
      const double s = side == 0 ? 1.0 : -1.0;
      d.joint_offset[18 + side] = Vector3d(0.5 * s * length, 0, 0);
      for (int j : {20 + side, 22 + side})
        d.joint_offset[j] = Vector3d(s * length, 0, 0);
      d.leaf_end_offset[22 + side] = Vector3d(s * length, 0, 0);
    }
  }
  // 3 torso_length.
  {
    const double length = 0.03;
    ShapeDesign& d = designs[3];
    d.joint_offset[3] = Vector3d(0, 0.25 * length, 0);
    d.joint_offset[6] = Vector3d(0, 0.55 * length, 0);
    d.joint_offset[9] = Vector3d(0, 0.75 * length, 0);
    for (int j = 12; j < kNumJoints; ++j)
      d.joint_offset[j] = Vector3d(0, length, 0);
    for (int j : {15, 22, 23}) d.leaf_end_offset[j] = Vector3d(0, length, 0);
  }
  // 4 shoulder_width.
  {
    const double width = 0.02;
    ShapeDesign& d = designs[4];
    for (int j = 13; j < kNumJoints; ++j) {
      if (j == 15) continue;
      const double s = Side(j);
      d.joint_offset[j] = Vector3d(s * (j <= 14 ? 0.3 : 1.0) * width, 0, 0);
    }
    d.leaf_end_offset[22] = Vector3d(width, 0, 0);
    d.leaf_end_offset[23] = Vector3d(-width, 0, 0);
    d.extra = [width](
                  int bone, const Vector3d& v, const Vector3d&) -> Vector3d {
      if (bone != 9) return Vector3d::Zero();
      return Vector3d(0.5 * width * std::clamp(v.x() / 0.15, -1.0, 1.0), 0, 0);
    };
  }
  // 5 hip_width.
  {
    const double width = 0.015;
    ShapeDesign& d = designs[5];
    for (int j : {1, 2, 4, 5, 7, 8, 10, 11})
      d.joint_offset[j] = Vector3d(Side(j) * width, 0, 0);
    d.leaf_end_offset[10] = Vector3d(width, 0, 0);
    d.leaf_end_offset[11] = Vector3d(-width, 0, 0);
    // Pelvis, crotch and upper thighs: one smooth lateral stretch about the
    // midline (no crease), exactly `width` at the hip joints, fading out up the
    // waist; the outer hips (soft tissue over the joints) widen by up to 20%
    // more. Below the crotch the legs move rigidly with their joints (the
    // skinned part).
    const double hip_x = J(1).x(), pelvis_y = J(0).y(), spine2_y = J(6).y();
    const double hip_y = J(1).y();
    d.adjust = [=](const Vector3d& v, const Vector3d& skinned) -> Vector3d {
      constexpr double kOvershoot = 0.2;
      const double u = std::abs(v.x()) / hip_x;
      // C1: slope 1 / hip_x up to the joint, then easing into 1 + kOvershoot.
      const double s = std::min(1.0, (u - 1.0) / (2.0 * kOvershoot));
      const double profile =
          u <= 1.0 ? u : 1.0 + kOvershoot * (1.0 - (1.0 - s) * (1.0 - s));
      const double waist =
          std::clamp((spine2_y - v.y()) / (spine2_y - pelvis_y), 0.0, 1.0);
      const double stretch = std::copysign(width * profile * waist, v.x());
      const double lambda = CrotchZone(hip_y, v.y());
      return Vector3d(lambda * stretch + (1.0 - lambda) * skinned.x(), 0, 0);
    };
  }
  // 6 belly: radial growth of the trunk in the horizontal plane, most at the
  // front, full from spine1 to spine3 and half above and below. The amount is a
  // smooth function of height (steps per spine bone would show as ridges).
  const double spine1_y = J(3).y(), spine3_y = J(9).y();
  designs[6].extra =
      [=](int bone, const Vector3d& v, const Vector3d& closest) -> Vector3d {
    if (bone != 0 && bone != 3 && bone != 6 && bone != 9) {
      return Vector3d::Zero();
    }
    constexpr double kHalfWidth = 0.06;
    const double amount =
        0.5 + 0.5 * (SmoothStep((v.y() - spine1_y) / kHalfWidth) -
                     SmoothStep((v.y() - spine3_y) / kHalfWidth));
    Vector3d horizontal = v - closest;
    horizontal.y() = 0.0;
    const double norm = horizontal.norm();
    if (norm < 1e-6) return Vector3d::Zero();
    horizontal /= norm;
    const double front = std::max(0.0, horizontal.z());
    return amount * 0.015 * (0.6 + 0.8 * front) * horizontal;
  };
  // 7 arm_girth, 8 leg_girth: radial growth around the limb axes.
  designs[7].extra =
      [](int bone, const Vector3d& v, const Vector3d& closest) -> Vector3d {
    const double amount = (bone == 16 || bone == 17)   ? 0.008
                          : (bone == 18 || bone == 19) ? 0.005
                                                       : 0.0;
    return amount * Radial(v, closest);
  };
  designs[8].extra =
      [](int bone, const Vector3d& v, const Vector3d& closest) -> Vector3d {
    const double amount = (bone == 1 || bone == 2)   ? 0.012
                          : (bone == 4 || bone == 5) ? 0.007
                                                     : 0.0;
    return amount * Radial(v, closest);
  };
  // At the crotch the two thighs' radial directions oppose each other across
  // the crease: fade the growth out towards the midline there (the inner thighs
  // grow into each other anyway).
  const double hip_y = J(1).y();
  designs[8].adjust = [hip_y](const Vector3d& v,
                              const Vector3d& skinned) -> Vector3d {
    const double midline = 1.0 - SmoothStep(2.0 * std::abs(v.x()) / 0.06 - 1.0);
    return (1.0 - CrotchZone(hip_y, v.y()) * midline) * skinned;
  };
  // 9 head_size: scale about the head joint.
  const Vector3d head = J(15);
  designs[9].extra =
      [head](int bone, const Vector3d& v, const Vector3d&) -> Vector3d {
    return bone == 15 ? Vector3d(0.06 * (v - head)) : Vector3d::Zero();
  };
  return designs;
}

}  // namespace

RestJoints DefaultBodyRestJoints() {
  RestJoints joints;
  auto set = [&](int i, double x, double y, double z) {
    joints.row(i) << x, y, z;
  };
  set(0, 0.0, -0.22, 0.02);
  set(3, 0.0, -0.11, 0.0);
  set(6, 0.0, 0.025, 0.01);
  set(9, 0.0, 0.085, 0.03);
  set(12, 0.0, 0.295, -0.01);
  set(15, 0.0, 0.37, 0.04);
  set(1, 0.07, -0.31, 0.015);
  set(4, 0.1, -0.70, 0.01);
  set(7, 0.09, -1.10, -0.03);
  set(10, 0.115, -1.16, 0.095);
  set(13, 0.08, 0.205, 0.0);
  set(16, 0.185, 0.24, -0.01);
  set(18, 0.45, 0.22, -0.03);
  set(20, 0.71, 0.22, -0.03);
  set(22, 0.79, 0.212, -0.035);
  for (size_t s = 0; s < kLeftJoints.size(); ++s) {
    joints.row(kRightJoints[s]) =
        Mirror(joints.row(kLeftJoints[s]).transpose()).transpose();
  }
  return joints;
}

BodyModel MakeDefaultBody(const DefaultBodyOptions& options) {
  CHECK_GT(options.voxel_size, 0.0);
  const RestJoints joints = DefaultBodyRestJoints();
  const std::vector<Part> parts = BodyParts(joints);
  const double blend = options.blend_radius;
  auto body_sdf = [&](const Vector3d& p) {
    double d = parts[0].Distance(p);
    for (size_t i = 1; i < parts.size(); ++i) {
      d = SmoothMin(d,
                    parts[i].Distance(p),
                    i < kNumTorsoParts ? kTorsoBlendScale * blend : blend);
    }
    return d;
  };

  // Lattice symmetric about x = 0 so that left and right are sampled alike.
  const Vector3d box_min(-0.98, -1.24, -0.2), box_max(0.98, 0.6, 0.26);
  IsoSurfaceGrid grid;
  grid.voxel_size = options.voxel_size;
  for (int axis = 0; axis < 3; ++axis) {
    const int cells = static_cast<int>(
        std::ceil((box_max[axis] - box_min[axis]) / grid.voxel_size));
    grid.resolution[axis] = cells + 1;
    const double center = 0.5 * (box_min[axis] + box_max[axis]);
    grid.min_corner[axis] = center - 0.5 * cells * grid.voxel_size;
  }
  TriangleMesh mesh = ExtractIsoSurface(body_sdf, grid);
  KeepLargestComponent(&mesh);
  TaubinSmooth(options.smoothing_iterations, &mesh);
  RelaxTangentially(kRelaxIterations, &mesh);
  const int num_vertices = mesh.num_vertices();
  CHECK_GT(num_vertices, 100);

  BodyModel model;
  model.source = "default";
  model.parents = kSmplParents;
  model.v_template.resize(num_vertices, 3);
  for (int v = 0; v < num_vertices; ++v)
    model.v_template.row(v) = mesh.vertices[v].transpose();
  model.faces.resize(mesh.num_faces(), 3);
  for (int f = 0; f < mesh.num_faces(); ++f)
    model.faces.row(f) = mesh.faces[f].transpose();
  // No pose blend shapes: posedirs stays empty.
  model.posedirs.resize(0, 0);

  // Skinning weights: soft-max over the parts' distances (the part a vertex
  // lies on wins; where parts blend, so do their joints), then smoothed over
  // the mesh adjacency.
  const double temperature = 0.01;
  Eigen::MatrixXd weights = Eigen::MatrixXd::Zero(num_vertices, kNumJoints);
  ParallelFor(0, num_vertices, [&](int64_t v) {
    const Vector3d p = mesh.vertices[v];
    std::vector<double> distance(parts.size());
    double nearest = 1e300;
    for (size_t i = 0; i < parts.size(); ++i) {
      distance[i] = parts[i].Distance(p);
      nearest = std::min(nearest, distance[i]);
    }
    double torso = 0.0;
    for (size_t i = 0; i < parts.size(); ++i) {
      const double affinity = std::exp(-(distance[i] - nearest) / temperature);
      if (i < kNumTorsoParts) {
        torso += affinity;
      } else {
        weights(v, parts[i].joint) += affinity;
      }
    }
    // The torso ellipsoids are shaped for the silhouette, not placed on the
    // spine bones, so their share goes to the spine bone whose span contains
    // the vertex's height.
    const std::array<double, kSpineChain.size()> spine =
        SpineWeights(joints, p.y());
    for (size_t s = 0; s < kSpineChain.size(); ++s)
      weights(v, kSpineChain[s]) += torso * spine[s];
  });
  const std::vector<std::vector<int>> neighbours = VertexNeighbours(mesh);
  Eigen::MatrixXd smoothed(num_vertices, kNumJoints);
  for (int it = 0; it < options.weight_smoothing_iterations; ++it) {
    ParallelFor(0, num_vertices, [&](int64_t v) {
      Eigen::Matrix<double, 1, kNumJoints> mean =
          Eigen::Matrix<double, 1, kNumJoints>::Zero();
      for (int n : neighbours[v]) mean += weights.row(n) / weights.row(n).sum();
      smoothed.row(v) =
          0.5 * weights.row(v) / weights.row(v).sum() +
          0.5 * mean / std::max<double>(1.0, neighbours[v].size());
    });
    weights.swap(smoothed);
  }
  for (int v = 0; v < num_vertices; ++v) {
    weights.row(v) /= weights.row(v).sum();
    // Keep the weights sparse.
    for (int j = 0; j < kNumJoints; ++j) {
      if (weights(v, j) < 1e-3) weights(v, j) = 0.0;
    }
    weights.row(v) /= weights.row(v).sum();
  }
  model.skinning_weights = weights;

  // Shape directions.
  const std::vector<ShapeDesign> designs = ShapeDesigns(joints);
  std::array<Vector3d, kNumJoints> bone_start, bone_end;
  for (int i = 0; i < kNumJoints; ++i) {
    bone_start[i] = joints.row(i).transpose();
    bone_end[i] = BoneEnd(joints, i);
  }
  model.shapedirs =
      Eigen::MatrixXd::Zero(3 * num_vertices, kNumDefaultBodyBetas);
  const Vector3d pelvis = joints.row(0).transpose();
  ParallelFor(0, num_vertices, [&](int64_t v) {
    const Vector3d p = mesh.vertices[v];
    model.shapedirs.block<3, 1>(3 * v, 0) = 0.04 * (p - pelvis);
    for (int k = 1; k < kNumDefaultBodyBetas; ++k) {
      const ShapeDesign& design = designs[k];
      Vector3d displacement = Vector3d::Zero();
      for (int i = 0; i < kNumJoints; ++i) {
        const double w = weights(v, i);
        if (w == 0.0) continue;
        const double t = SegmentParameter(p, bone_start[i], bone_end[i]);
        const int end_joint = BoneEndJoint(i);
        const Vector3d& end_offset = end_joint < 0
                                         ? design.leaf_end_offset[i]
                                         : design.joint_offset[end_joint];
        Vector3d part = (1.0 - t) * design.joint_offset[i] + t * end_offset;
        if (design.extra) {
          part += design.extra(
              i, p, bone_start[i] + t * (bone_end[i] - bone_start[i]));
        }
        displacement += w * part;
      }
      if (design.adjust) displacement = design.adjust(p, displacement);
      model.shapedirs.block<3, 1>(3 * v, k) = displacement;
    }
  });

  // Joint regressor: each joint a convex combination of the vertices around it
  // whose mean is exactly the designed joint and whose mean displacement under
  // every shape coefficient is (as far as the vertices around it allow) the
  // designed joint offset: the joint then moves with the surface the way the
  // design moves the bones, and a limb rotates about the point it was built
  // around for every shape. (Height is a uniform scale, affine, so matching the
  // position matches it too.)
  model.j_regressor = Eigen::MatrixXd::Zero(kNumJoints, num_vertices);
  // Position, then the displacement of every coefficient but height.
  constexpr int kNumRegressorFeatures = 3 * kNumDefaultBodyBetas;
  ParallelFor(0, kNumJoints, [&](int64_t j) {
    const Vector3d joint = joints.row(j).transpose();
    double nearest = 1e300;
    for (const Vector3d& p : mesh.vertices)
      nearest = std::min(nearest, (p - joint).norm());
    const double radius = 1.5 * nearest + 0.03;
    const double sigma = 0.5 * radius;
    std::vector<int> ids;
    std::vector<double> prior;
    for (int v = 0; v < num_vertices; ++v) {
      const double d = (mesh.vertices[v] - joint).norm();
      if (d > radius) continue;
      ids.push_back(v);
      prior.push_back(std::exp(-0.5 * d * d / (sigma * sigma)));
    }
    std::vector<Eigen::Matrix<double, kNumRegressorFeatures, 1>> features(
        ids.size());
    for (size_t i = 0; i < ids.size(); ++i) {
      features[i].head<3>() = mesh.vertices[ids[i]] - joint;
      for (int k = 1; k < kNumDefaultBodyBetas; ++k) {
        const Vector3d offset = model.shapedirs.block<3, 1>(3 * ids[i], k);
        features[i].segment<3>(3 * k) =
            (offset - designs[k].joint_offset[j]) / kShapeFeatureUnit;
      }
    }
    const std::vector<double> w =
        ConvexWeightsWithMeans(features, prior, 3, kShapeFeatureSoftness);
    for (size_t i = 0; i < ids.size(); ++i) model.j_regressor(j, ids[i]) = w[i];
  });
  return model;
}

}  // namespace pina
