// BodyModel: an SMPL-compatible skinned body (template mesh, shape and pose
// blend shapes, joint regressor, skinning weights, kinematic tree) and its
// forward kinematics / linear blend skinning, templated on the scalar type so
// Ceres can differentiate poses.
//
// Conventions (same as SMPL): the template is in the zero ("T") pose; pose is
// 24 axis-angle vectors (72 values, joint 0 = global orientation); the bone
// transform G_i maps a point of the shaped zero-pose body to posed space:
//   x_posed = sum_i w_i (R_i x + t_i),  with G_i = G_parent(i)
//   [Rodrigues(pose_i) | j_i - j_parent] followed by removing the rest joint,
//   G_i <- G_i [I | -j_i], and adding `translation`.
#ifndef PINA_CERES_BODY_BODY_MODEL_H_
#define PINA_CERES_BODY_BODY_MODEL_H_

#include <Eigen/Core>
#include <array>
#include <string>
#include <vector>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

using RestJoints = Eigen::Matrix<double, kNumJoints, 3>;
template <typename T>
using BoneTransforms = std::array<Eigen::Matrix<T, 3, 4>, kNumJoints>;
// SMPL's pose blend shape feature: (R_j - I) row-major for joints 1..23 (207
// values).
inline constexpr int kNumPoseFeatures = 9 * (kNumJoints - 1);
template <typename T>
using PoseFeature =
    Eigen::Matrix<T, Eigen::Dynamic, 1>;  // Heap: 207 Jets are large.

struct BodyModel {
  Eigen::MatrixXd v_template;  // (V, 3)
  Eigen::MatrixXd
      shapedirs;             // (3V, B): row 3 * v + axis, column = coefficient.
  Eigen::MatrixXd posedirs;  // (3V, 207), or empty when there are none.
  Eigen::MatrixXd j_regressor;       // (24, V)
  Eigen::MatrixXd skinning_weights;  // (V, 24), rows sum to 1.
  std::array<int, kNumJoints> parents = kSmplParents;
  Eigen::MatrixXi faces;           // (F, 3)
  std::string source = "default";  // File it was loaded from, for messages.

  int num_vertices() const { return static_cast<int>(v_template.rows()); }
  int num_betas() const { return static_cast<int>(shapedirs.cols()); }
  bool has_pose_blend_shapes() const { return posedirs.size() > 0; }

  // Throws InputError naming `source` and the first inconsistent array.
  void Validate() const;
};

// Reads an SMPL-layout .npz (v_template, shapedirs, posedirs, J_regressor,
// weights, kintree_table, f; float32/float64; C or Fortran order). Throws
// InputError naming the file, the array and the expected shape.
BodyModel ReadBodyModel(const std::string& path);
// Writes the same layout (float64, posedirs omitted when empty; f and
// kintree_table as <i8 with the root's parent -1, which NumPy users can compare
// with < 0). Atomic.
void WriteBodyModel(const std::string& path, const BodyModel& model);
// `path` empty: the shipped default body (MakeDefaultBody()); otherwise
// ReadBodyModel.
BodyModel LoadBodyModelOrDefault(const std::string& path);

// v_template + shapedirs * betas as (V, 3). `betas` may be shorter than
// num_betas (the rest are zero); longer is an InputError.
Eigen::MatrixXd ShapedVertices(const BodyModel& model,
                               const Eigen::VectorXd& betas);
// J_regressor * ShapedVertices.
RestJoints ComputeRestJoints(const BodyModel& model,
                             const Eigen::VectorXd& betas);

// Rodrigues' formula, well defined (and differentiable) at zero rotation.
template <typename T>
Eigen::Matrix<T, 3, 3> AxisAngleToRotation(const T* axis_angle);

// The pose blend shape feature of `pose` (72 values).
template <typename T>
PoseFeature<T> ComputePoseFeature(const T* pose);

// Forward kinematics: bone transforms for `pose` (72) and `translation` (3).
// `parents` must have the root at 0 and parents[i] < i (BodyModel::Validate
// checks it).
template <typename T>
void ComputeBoneTransforms(const std::array<int, kNumJoints>& parents,
                           const RestJoints& rest_joints,
                           const T* pose,
                           const T* translation,
                           BoneTransforms<T>* bone_transforms);
// The same with rest joints of the scalar type, for joints that depend on
// differentiated shape coefficients.
template <typename T>
void ComputeBoneTransforms(
    const std::array<int, kNumJoints>& parents,
    const std::array<Eigen::Matrix<T, 3, 1>, kNumJoints>& rest_joints,
    const T* pose,
    const T* translation,
    BoneTransforms<T>* bone_transforms);

// The body's faces on `vertices` (posed or shaped, in the model's vertex
// order).
TriangleMesh BodyMesh(const BodyModel& body,
                      std::vector<Eigen::Vector3d> vertices);

// Poses a body of fixed shape. Construct once per shape; Pose() is templated so
// pose and translation can be Ceres Jets.
class BodyPoser {
 public:
  // Keeps a reference to `model`, which must outlive the poser.
  BodyPoser(const BodyModel& model, const Eigen::VectorXd& betas);

  const RestJoints& rest_joints() const { return rest_joints_; }
  const Eigen::MatrixXd& shaped_vertices() const { return shaped_vertices_; }
  const BodyModel& model() const { return model_; }

  // Posed position of vertex v (pose blend shapes applied when the model has
  // them).
  template <typename T>
  Eigen::Matrix<T, 3, 1> PoseVertex(int v,
                                    const BoneTransforms<T>& bone_transforms,
                                    const T* pose) const;
  // Same with the feature precomputed by ComputePoseFeature (ignored, and may
  // be empty, when the model has no pose blend shapes): use it when posing many
  // vertices.
  template <typename T>
  Eigen::Matrix<T, 3, 1> PoseVertex(int v,
                                    const BoneTransforms<T>& bone_transforms,
                                    const PoseFeature<T>& pose_feature) const;
  // All posed vertices (double), and optionally the bone transforms.
  Eigen::MatrixXd PoseVertices(
      const PoseVector& pose,
      const Eigen::Vector3d& translation,
      BoneTransforms<double>* bone_transforms = nullptr) const;
  // The posed body as a mesh with the model's faces.
  TriangleMesh PosedMesh(const PoseVector& pose,
                         const Eigen::Vector3d& translation) const;

 private:
  const BodyModel& model_;
  Eigen::MatrixXd shaped_vertices_;  // (V, 3)
  RestJoints rest_joints_;
};

}  // namespace pina

#include "pina_ceres/body/body_model_impl.h"

#endif  // PINA_CERES_BODY_BODY_MODEL_H_
