#include "pina_ceres/synth/body_proportions.h"

#include <array>
#include <random>

#include "pina_ceres/util/error.h"

namespace pina {
namespace {

using Eigen::Matrix3d;
using Eigen::Vector3d;

using BoneMaps = std::array<Matrix3d, kNumJoints>;

// (bone, chain child) pairs of the scaled chains.
constexpr std::array<std::array<int, 2>, 4> kLegBones = {
    {{1, 4}, {2, 5}, {4, 7}, {5, 8}}};
constexpr std::array<std::array<int, 2>, 4> kArmBones = {
    {{16, 18}, {17, 19}, {18, 20}, {19, 21}}};
constexpr std::array<std::array<int, 2>, 4> kTorsoBones = {
    {{0, 3}, {3, 6}, {6, 9}, {9, 12}}};

// Per-bone linear maps, from the template's rest joints.
BoneMaps MakeBoneMaps(const RestJoints& joints,
                      const BodyProportions& proportions) {
  BoneMaps maps;
  maps.fill(Matrix3d::Identity());
  const auto stretch = [&](const auto& bones, double scale) {
    for (const std::array<int, 2>& bone : bones) {
      const Vector3d axis =
          (joints.row(bone[1]) - joints.row(bone[0])).transpose().normalized();
      maps[bone[0]] += (scale - 1.0) * axis * axis.transpose();
    }
  };
  stretch(kLegBones, proportions.leg_scale);
  stretch(kArmBones, proportions.arm_scale);
  stretch(kTorsoBones, proportions.torso_scale);
  maps[kHead] *= proportions.head_scale;
  return maps;
}

// j'_root = j_root, j'_k = j'_parent + M_parent (j_k - j_parent).
RestJoints PlaceJoints(const std::array<int, kNumJoints>& parents,
                       const BoneMaps& maps,
                       const RestJoints& joints) {
  RestJoints placed;
  placed.row(0) = joints.row(0);
  for (int k = 1; k < kNumJoints; ++k) {
    const int parent = parents[k];
    placed.row(k) =
        placed.row(parent) +
        (maps[parent] * (joints.row(k) - joints.row(parent)).transpose())
            .transpose();
  }
  return placed;
}

// Per vertex: sum_i w_vi M_i.
std::vector<Matrix3d> VertexMaps(const BodyModel& body, const BoneMaps& maps) {
  std::vector<Matrix3d> vertex_maps(body.num_vertices(), Matrix3d::Zero());
  for (int v = 0; v < body.num_vertices(); ++v) {
    for (int i = 0; i < kNumJoints; ++i) {
      const double w = body.skinning_weights(v, i);
      if (w != 0.0) vertex_maps[v] += w * maps[i];
    }
  }
  return vertex_maps;
}

// v' = sum_i w_vi (j'_i + M_i (v - j_i)) for (V, 3) vertices (or a shape
// direction: the map is linear), with j regressed from `vertices`.
Eigen::MatrixXd MapVertices(const BodyModel& body,
                            const BoneMaps& maps,
                            const std::vector<Matrix3d>& vertex_maps,
                            const Eigen::MatrixXd& vertices) {
  const RestJoints joints = body.j_regressor * vertices;
  const RestJoints placed = PlaceJoints(body.parents, maps, joints);
  // Per bone: c_i = j'_i - M_i j_i, so that v' = (sum_i w M_i) v + sum_i w c_i.
  std::array<Vector3d, kNumJoints> offsets;
  for (int i = 0; i < kNumJoints; ++i) {
    offsets[i] =
        placed.row(i).transpose() - maps[i] * joints.row(i).transpose();
  }
  Eigen::MatrixXd mapped(vertices.rows(), 3);
  for (int v = 0; v < body.num_vertices(); ++v) {
    Vector3d offset = Vector3d::Zero();
    for (int i = 0; i < kNumJoints; ++i) {
      const double w = body.skinning_weights(v, i);
      if (w != 0.0) offset += w * offsets[i];
    }
    mapped.row(v) =
        (vertex_maps[v] * vertices.row(v).transpose() + offset).transpose();
  }
  return mapped;
}

void CheckProportions(const BodyModel& body,
                      const BodyProportions& proportions) {
  for (const auto& [name, scale] :
       {std::pair<const char*, double>{"leg", proportions.leg_scale},
        {"arm", proportions.arm_scale},
        {"torso", proportions.torso_scale},
        {"head", proportions.head_scale}}) {
    PINA_INPUT_CHECK(scale >= 0.5 && scale <= 2.0,
                     name,
                     " scale must be in [0.5, 2], got ",
                     scale);
  }
  PINA_INPUT_CHECK(body.parents == kSmplParents,
                   body.source,
                   ": body proportions need the SMPL kinematic tree");
}

// Vertical shift that puts the scaled template's lowest vertex at the
// original's height (zero without keep_floor).
double FloorShift(const BodyModel& body,
                  const Eigen::MatrixXd& scaled_template,
                  const BodyProportions& proportions) {
  if (!proportions.keep_floor) return 0.0;
  return body.v_template.col(1).minCoeff() - scaled_template.col(1).minCoeff();
}

}  // namespace

BodyModel ScaleBodyProportions(const BodyModel& body,
                               const BodyProportions& proportions) {
  CheckProportions(body, proportions);
  const RestJoints template_joints = body.j_regressor * body.v_template;
  const BoneMaps maps = MakeBoneMaps(template_joints, proportions);
  const std::vector<Matrix3d> vertex_maps = VertexMaps(body, maps);
  const int num_vertices = body.num_vertices();

  BodyModel scaled = body;
  scaled.v_template = MapVertices(body, maps, vertex_maps, body.v_template);
  scaled.v_template.col(1).array() +=
      FloorShift(body, scaled.v_template, proportions);
  Eigen::MatrixXd direction(num_vertices, 3);
  for (int b = 0; b < body.num_betas(); ++b) {
    for (int v = 0; v < num_vertices; ++v) {
      direction.row(v) = body.shapedirs.block<3, 1>(3 * v, b).transpose();
    }
    const Eigen::MatrixXd mapped =
        MapVertices(body, maps, vertex_maps, direction);
    for (int v = 0; v < num_vertices; ++v) {
      scaled.shapedirs.block<3, 1>(3 * v, b) = mapped.row(v).transpose();
    }
  }
  // Pose blend shapes are rest-pose offsets added after the joints are
  // regressed: only the linear part applies.
  for (int v = 0; v < num_vertices && body.has_pose_blend_shapes(); ++v) {
    scaled.posedirs.middleRows<3>(3 * v) =
        vertex_maps[v] * body.posedirs.middleRows<3>(3 * v);
  }
  scaled.source = StrCat(body.source,
                         " scaled (legs ",
                         proportions.leg_scale,
                         ", arms ",
                         proportions.arm_scale,
                         ", torso ",
                         proportions.torso_scale,
                         ", head ",
                         proportions.head_scale,
                         ")");
  scaled.Validate();
  return scaled;
}

RestJoints ScaledRestJoints(const BodyModel& body,
                            const BodyProportions& proportions,
                            const Eigen::VectorXd& betas) {
  CheckProportions(body, proportions);
  const RestJoints template_joints = body.j_regressor * body.v_template;
  const BoneMaps maps = MakeBoneMaps(template_joints, proportions);
  RestJoints placed =
      PlaceJoints(body.parents, maps, ComputeRestJoints(body, betas));
  if (proportions.keep_floor) {
    const Eigen::MatrixXd scaled_template =
        MapVertices(body, maps, VertexMaps(body, maps), body.v_template);
    // The regressor's rows sum to one (a weighted mean), so the joints move
    // with the shifted vertices.
    const Eigen::VectorXd row_sums = body.j_regressor.rowwise().sum();
    placed.col(1) += FloorShift(body, scaled_template, proportions) * row_sums;
  }
  return placed;
}

Eigen::VectorXd RandomBetas(int num_betas, double amplitude, uint64_t seed) {
  PINA_INPUT_CHECK(num_betas >= 0, "number of betas must not be negative");
  PINA_INPUT_CHECK(amplitude >= 0,
                   "random betas amplitude must not be negative, got ",
                   amplitude);
  std::mt19937_64 random(seed);
  Eigen::VectorXd betas(num_betas);
  for (int b = 0; b < num_betas; ++b) {
    const double unit = static_cast<double>(random() >> 11) * 0x1.0p-53;
    betas[b] = amplitude * (2.0 * unit - 1.0);
  }
  return betas;
}

}  // namespace pina
