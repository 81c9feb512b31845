// The body model as pose initialisation differentiates it: forward kinematics
// of pose, translation AND shape (the rest joints move with the betas) once per
// evaluation point with Ceres Jets, and body points (a vertex, a point inside a
// triangle, a mix of joints) whose posed position and Jacobian are cheap linear
// combinations of the bone transforms' derivatives. A BodyStateCache (a Ceres
// EvaluationCallback) computes the state of every frame once per evaluation
// point; residual blocks only read it.
//
// Parameter blocks of a frame: pose (72, SMPL axis-angle), translation (3) and
// the shape shared by all frames (kFitBetas values; a model with fewer betas
// gets zero shape directions for the rest, one with more fits the first
// kFitBetas and keeps the others at zero).
//
// Pose blend shapes (SMPL posedirs) are not applied while fitting: they move
// the surface by a few millimetres and would make every point depend on all 207
// pose features. The written proxy meshes include them (BodyPoser::PosedMesh).
#ifndef PINA_CERES_INIT_BODY_FIT_MODEL_H_
#define PINA_CERES_INIT_BODY_FIT_MODEL_H_

#include <ceres/evaluation_callback.h>

#include <Eigen/Core>
#include <array>
#include <cstdint>
#include <utility>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/skeleton.h"

namespace pina {

inline constexpr int kFitBetas = 10;
inline constexpr int kFitTranslation = 3;
// Columns of a body point's Jacobian: pose, translation, betas.
inline constexpr int kFitParameters =
    kNumPoseParameters + kFitTranslation + kFitBetas;
inline constexpr int kFitTranslationOffset = kNumPoseParameters;
inline constexpr int kFitBetasOffset = kNumPoseParameters + kFitTranslation;

using FitJacobian = Eigen::Matrix<double, 3, kFitParameters, Eigen::RowMajor>;
using BetasVector = Eigen::Matrix<double, kFitBetas, 1>;

// The linear shape model, skinning weights as sparse lists, and the faces.
class BodyFitModel {
 public:
  // Keeps a reference to `model`, which must outlive this object.
  explicit BodyFitModel(const BodyModel& model);

  const BodyModel& model() const { return model_; }
  int num_vertices() const { return model_.num_vertices(); }
  // min(kFitBetas, model betas).
  int num_active_betas() const { return num_active_betas_; }

  // Rest vertex v for `betas` (kFitBetas values).
  Eigen::Vector3d ShapedVertex(int v, const double* betas) const;
  // 3 x kFitBetas shape directions of vertex v (zero columns past the model's).
  const Eigen::Matrix<double, 3, kFitBetas>& ShapeDirections(int v) const {
    return shape_directions_[v];
  }
  const Eigen::Vector3d& TemplateVertex(int v) const {
    return template_vertices_[v];
  }
  // (joint, weight) pairs with weight != 0.
  const std::vector<std::pair<int, double>>& Weights(int v) const {
    return weights_[v];
  }
  // Rest joints: template_joints + sum_b joint_shape_directions[b] * beta_b.
  const RestJoints& template_joints() const { return template_joints_; }
  const std::array<RestJoints, kFitBetas>& joint_shape_directions() const {
    return joint_shape_directions_;
  }
  // Bit a set when joint a is `joint` or one of its ancestors: the joints
  // whose pose moves `joint`'s bone.
  uint32_t Chain(int joint) const { return chains_[joint]; }

 private:
  const BodyModel& model_;
  int num_active_betas_ = 0;
  std::vector<Eigen::Vector3d> template_vertices_;
  std::vector<Eigen::Matrix<double, 3, kFitBetas>> shape_directions_;
  std::vector<std::vector<std::pair<int, double>>> weights_;
  RestJoints template_joints_;
  std::array<RestJoints, kFitBetas> joint_shape_directions_;
  std::array<uint32_t, kNumJoints> chains_{};
};

// Bone transforms (x_posed = R_j x_rest + t_j) and posed joint positions at one
// parameter point, optionally with their derivatives by all kFitParameters.
struct BodyState {
  // The parameters this state was computed at (pose, translation, betas).
  std::array<double, kFitParameters> parameters{};
  bool has_derivatives = false;
  std::array<Eigen::Matrix3d, kNumJoints> rotation;
  std::array<Eigen::Vector3d, kNumJoints> translation;
  std::array<Eigen::Vector3d, kNumJoints> joint;  // Posed joint positions.
  // Rows 0..8: d rotation (row-major entries), rows 9..11: d translation.
  std::array<Eigen::Matrix<double, 12, kFitParameters, Eigen::RowMajor>,
             kNumJoints>
      transform_jacobian;
  std::array<FitJacobian, kNumJoints> joint_jacobian;

  const double* betas() const { return parameters.data() + kFitBetasOffset; }
  // True when computed at exactly these blocks.
  bool Matches(const double* pose,
               const double* translation,
               const double* betas) const;
};

// Forward kinematics; derivatives from one pass with
// ceres::Jet<double, kFitParameters>.
void ComputeBodyState(const BodyFitModel& model,
                      const double* pose,
                      const double* translation,
                      const double* betas,
                      bool with_derivatives,
                      BodyState* state);

// All posed vertices (V rows) at `state` (linear blend skinning, no pose blend
// shapes).
std::vector<Eigen::Vector3d> PosedVertices(const BodyFitModel& model,
                                           const BodyState& state);

// A point attached to the body: a weighted sum of vertices (a vertex, or a
// point inside a triangle given by barycentric weights) or of posed joints.
// Precomputes its linear skinning form, q = sum_j R_j (m_j + D_j betas) + a_j
// t_j, so that Evaluate costs a few joints times kFitParameters.
class BodyPoint {
 public:
  static BodyPoint Vertex(const BodyFitModel& model, int vertex);
  static BodyPoint OnTriangle(const BodyFitModel& model,
                              const Eigen::Vector3i& vertices,
                              const Eigen::Vector3d& barycentric);
  static BodyPoint JointMix(const std::vector<std::pair<int, double>>& joints);

  // Position and (when `jacobian` is not null) its derivative by the
  // parameters. `state` must have derivatives when `jacobian` is requested.
  void Evaluate(const BodyState& state,
                Eigen::Vector3d* position,
                FitJacobian* jacobian) const;
  // Bit j set when the pose of joint j can move the point (the union of its
  // bones' chains): its Jacobian is zero in the other joints' columns.
  uint32_t Chain(const BodyFitModel& model) const;

 private:
  struct Term {
    int joint = 0;
    uint32_t chain = 0;                         // BodyFitModel::Chain(joint).
    double weight = 0;                          // a_j
    Eigen::Vector3d rest_point;                 // m_j at betas = 0.
    Eigen::Matrix<double, 3, kFitBetas> shape;  // D_j
  };
  std::vector<Term> terms_;                          // Skinned form.
  std::vector<std::pair<int, double>> joint_terms_;  // Joint mix.
};

// Computes the BodyState of every registered frame once per evaluation point
// (with derivatives when Ceres asks for Jacobians). Thread safe to read during
// an evaluation. Entries must be registered before the solve and their blocks
// must stay at fixed addresses.
class BodyStateCache : public ceres::EvaluationCallback {
 public:
  explicit BodyStateCache(const BodyFitModel& model) : model_(model) {}

  // Returns the index of the frame's state.
  int AddFrame(const double* pose,
               const double* translation,
               const double* betas);
  const BodyState& state(int index) const { return entries_[index].state; }

  void PrepareForEvaluation(bool evaluate_jacobians,
                            bool new_evaluation_point) override;

 private:
  struct Entry {
    const double* pose;
    const double* translation;
    const double* betas;
    BodyState state;
  };
  const BodyFitModel& model_;
  std::vector<Entry> entries_;
};

}  // namespace pina

#endif  // PINA_CERES_INIT_BODY_FIT_MODEL_H_
