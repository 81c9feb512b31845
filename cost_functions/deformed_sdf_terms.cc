// The deformed-space SDF and normal terms: correspondence search, root choice
// and refinement shared by all three, then each term's residuals and its
// vector-Jacobian products through the networks, the pose and the roots.

#include "cost_functions/deformed_sdf_terms.h"

#include <glog/logging.h>

#include <Eigen/Dense>
#include <cmath>
#include <memory>

#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/implicit_gradient.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr int kShapeBlock = 0;
constexpr int kSkinningBlock = 1;
constexpr int kPoseBlock = 2;
constexpr int kTranslationBlock = 3;
constexpr int kNumBlocks = 4;
// Below this |det dF/dx_c| a Newton step is skipped (the root then fails the
// tolerance or LinearizeRoot's own singularity test).
constexpr double kSingularDeterminant = 1e-12;

// Which blocks a Run() differentiates: all false for residuals only.
struct WantedGradients {
  bool block[kNumBlocks] = {false, false, false, false};

  bool any() const { return block[0] || block[1] || block[2] || block[3]; }
  bool pose() const { return block[kPoseBlock] || block[kTranslationBlock]; }
  // Anything that reaches the root x_c* (everything but the shape weights).
  bool root() const { return block[kSkinningBlock] || pose(); }
};

WantedGradients Wanted(const SampleRange& range) {
  WantedGradients wanted;
  if (!range.takes_gradient() || range.gradients == nullptr) return wanted;
  for (int b = 0; b < kNumBlocks; ++b)
    wanted.block[b] = range.gradients[b] != nullptr;
  return wanted;
}

// The frame's bones (and their pose Jacobians when the pose is differentiated)
// and the shape network's pose input.
struct Frame {
  BoneTransforms<double> bones;
  // Held on the heap: 24 x 12 x 75 doubles (173 kB) are too much for the
  // stacks of worker threads.
  std::unique_ptr<BoneJacobians> bone_jacobians;
  Eigen::MatrixXd body_pose;  // 69 x 1; empty without pose conditioning.
};

Frame MakeFrame(const DeformedAvatarModel& model,
                double const* const* parameters,
                bool with_pose_jacobians) {
  Frame frame;
  const PoseVector pose = Eigen::Map<const PoseVector>(parameters[kPoseBlock]);
  const Eigen::Vector3d translation =
      Eigen::Map<const Eigen::Vector3d>(parameters[kTranslationBlock]);
  if (with_pose_jacobians) {
    frame.bone_jacobians = std::make_unique<BoneJacobians>();
    model.skeleton->BonesAndJacobians(
        pose, translation, &frame.bones, frame.bone_jacobians.get());
  } else {
    frame.bones = model.skeleton->Bones(pose, translation);
  }
  // The shape network is conditioned on the body pose without the global
  // orientation (it divides by pi itself).
  if (model.shape->options().pose_conditioning) {
    frame.body_pose = pose.tail<kBodyPoseDim>();
  }
  return frame;
}

// The chosen, refined roots of the samples of a range that have one.
struct Roots {
  std::vector<int> sample;  // M: the root's sample, relative to the range.
  std::vector<RootLinearization> linearizations;  // M.
  Eigen::MatrixXd canonical;                      // 3 x M: x_c*.

  int size() const { return static_cast<int>(sample.size()); }
};

Roots FindRoots(const DeformedAvatarModel& model,
                const double* shape_parameters,
                const NetworkSkinningField& field,
                const Frame& frame,
                const Eigen::Matrix3Xd& deformed) {
  if (deformed.cols() == 0) return Roots();
  const FieldSkinning skinning(field, frame.bones);
  Correspondences correspondences;
  if (model.search_grid != nullptr) {
    // Shared by the frame's terms and ranges (blended once per pose).
    const std::shared_ptr<const BlendedGridSkinning> blended =
        model.search_grid->Blended(
            *model.skinning, field.parameters(), frame.bones);
    CorrespondenceOptions search = model.search;
    // The grid only extrapolates outside its box: iterates leaving it are
    // dropped rather than converging to spurious roots there.
    if (search.canonical_box.isEmpty()) {
      search.canonical_box = model.search_grid->box();
    }
    correspondences = SearchCorrespondences(*blended, deformed, search);
  } else {
    correspondences = SearchCorrespondences(skinning, deformed, model.search);
  }
  const Precision search_precision =
      model.single_precision_search ? Precision::kSingle : Precision::kDouble;
  // One shape pass over every valid candidate of the range.
  const CandidateSelection selection = SelectMinimumSdf(
      correspondences,
      [&](const Eigen::Matrix3Xd& canonical, Eigen::VectorXd* sdf) {
        Eigen::MatrixXd values;
        model.shape->Values(shape_parameters,
                            canonical,
                            frame.body_pose,
                            &values,
                            nullptr,
                            search_precision);
        *sdf = values.row(0).transpose();
      });

  std::vector<int> chosen;
  for (int p = 0; p < static_cast<int>(selection.start.size()); ++p) {
    if (selection.start[p] >= 0) chosen.push_back(p);
  }
  const int num_chosen = static_cast<int>(chosen.size());
  Eigen::Matrix3Xd x(3, num_chosen), target(3, num_chosen);
  for (int m = 0; m < num_chosen; ++m) {
    x.col(m) = selection.canonical.col(chosen[m]);
    target.col(m) = deformed.col(chosen[m]);
  }
  if (num_chosen > 0) {
    Eigen::Matrix3Xd y;
    Matrix9Xd jacobians;
    for (int step = 0; step < model.newton_steps; ++step) {
      skinning.Deform(x, &y, &jacobians, nullptr);
      for (int m = 0; m < num_chosen; ++m) {
        const Eigen::Map<const Eigen::Matrix3d> jacobian(
            jacobians.col(m).data());
        if (std::abs(jacobian.determinant()) > kSingularDeterminant) {
          x.col(m) -= jacobian.inverse() * (y.col(m) - target.col(m));
        }
      }
    }
  }
  const std::vector<RootLinearization> linearizations =
      num_chosen > 0 ? LinearizeRoots(field, frame.bones, x)
                     : std::vector<RootLinearization>();

  Roots roots;
  for (int m = 0; m < num_chosen; ++m) {
    const RootLinearization& root = linearizations[m];
    const double residual =
        (root.bone_points * root.weights - target.col(m)).norm();
    if (root.singular || !(residual < model.search.converged_tolerance)) {
      continue;
    }
    roots.sample.push_back(chosen[m]);
    roots.linearizations.push_back(root);
  }
  roots.canonical.resize(3, roots.size());
  for (int m = 0; m < roots.size(); ++m) {
    roots.canonical.col(m) = roots.linearizations[m].canonical;
  }
  return roots;
}

// What the forward pass of a Run keeps for its backward pass.
struct DeformedForward {
  WantedGradients wanted;
  Frame frame;
  Roots roots;
  ShapeNetwork::Workspace shape_workspace;
  Eigen::MatrixXd values;             // 1 x M: f(x_c*).
  Eigen::MatrixXd spatial_gradients;  // 3 x M: grad f(x_c*) (when needed).
};

// Search, choice, refinement and the shape pass at the roots. Spatial gradients
// are computed when `with_spatial_gradients` (the normal term) or any root
// derivative is wanted; the workspace is kept when any derivative is.
void RunForward(const DeformedAvatarModel& model,
                const Eigen::Matrix3Xd& points,
                double const* const* parameters,
                int begin,
                int end,
                const WantedGradients& wanted,
                bool with_spatial_gradients,
                DeformedForward* forward) {
  forward->wanted = wanted;
  forward->frame = MakeFrame(model, parameters, wanted.pose());
  const NetworkSkinningField field(*model.skinning, parameters[kSkinningBlock]);
  forward->roots = FindRoots(model,
                             parameters[kShapeBlock],
                             field,
                             forward->frame,
                             points.middleCols(begin, end - begin));
  if (forward->roots.size() == 0) return;
  ShapeNetwork::Workspace* workspace =
      wanted.any() ? &forward->shape_workspace : nullptr;
  if (with_spatial_gradients || wanted.root()) {
    model.shape->ValuesAndGradients(parameters[kShapeBlock],
                                    forward->roots.canonical,
                                    forward->frame.body_pose,
                                    &forward->values,
                                    &forward->spatial_gradients,
                                    workspace);
  } else {
    model.shape->Values(parameters[kShapeBlock],
                        forward->roots.canonical,
                        forward->frame.body_pose,
                        &forward->values,
                        workspace);
  }
}

void AddPoseGradient(const PoseGradientVector& pose_gradient,
                     const WantedGradients& wanted,
                     double* const* gradients) {
  if (wanted.block[kPoseBlock]) {
    Eigen::Map<Eigen::Matrix<double, kNumPoseParameters, 1>>(
        gradients[kPoseBlock]) += pose_gradient.head<kNumPoseParameters>();
  }
  if (wanted.block[kTranslationBlock]) {
    Eigen::Map<Eigen::Vector3d>(gradients[kTranslationBlock]) +=
        pose_gradient.tail<3>();
  }
}

// Adds the pose-conditioning part dL/d(body pose) (69) into the pose block.
void AddBodyPoseGradient(const Eigen::MatrixXd& body_pose_gradient,
                         double* const* gradients) {
  if (body_pose_gradient.size() == 0) return;
  CHECK_EQ(body_pose_gradient.size(), kBodyPoseDim);
  Eigen::Map<Eigen::VectorXd>(gradients[kPoseBlock] + 3, kBodyPoseDim) +=
      Eigen::Map<const Eigen::VectorXd>(body_pose_gradient.data(),
                                        kBodyPoseDim);
}

// The skinning network's backward at the roots with dL/dw = weight_gradient
// (24 x M), after a fresh forward pass with a workspace.
void SkinningBackward(const DeformedAvatarModel& model,
                      const double* skinning_parameters,
                      const Eigen::MatrixXd& canonical,
                      const Eigen::MatrixXd& weight_gradient,
                      double* parameter_gradient) {
  SkinningNetwork::Workspace workspace;
  Eigen::MatrixXd weights;
  model.skinning->Weights(skinning_parameters, canonical, &weights, &workspace);
  model.skinning->Backward(skinning_parameters,
                           workspace,
                           weight_gradient,
                           Eigen::MatrixXd(),
                           parameter_gradient,
                           nullptr);
}

// The VJP of r_s = weight (f(x_c*_s) - target_s): dL/df_s = weight rw_s into
// the shape weights and pose conditioning, and u_s = dL/df_s grad f(x_c*_s) =
// dL/dx_c* through the root into pose, translation and skinning weights.
void SdfBackward(const DeformedAvatarModel& model,
                 double const* const* parameters,
                 double weight,
                 const double* residual_weights,
                 const DeformedForward& forward,
                 double* const* gradients) {
  const WantedGradients& wanted = forward.wanted;
  const Roots& roots = forward.roots;
  const int m_count = roots.size();
  if (m_count == 0) return;
  Eigen::MatrixXd value_gradient(1, m_count);
  for (int m = 0; m < m_count; ++m) {
    value_gradient(0, m) = weight * residual_weights[roots.sample[m]];
  }
  const bool pose_conditioning =
      wanted.block[kPoseBlock] && forward.frame.body_pose.size() > 0;
  if (wanted.block[kShapeBlock] || pose_conditioning) {
    Eigen::MatrixXd body_pose_gradient;
    model.shape->Backward(
        parameters[kShapeBlock],
        forward.shape_workspace,
        value_gradient,
        Eigen::MatrixXd(),
        wanted.block[kShapeBlock] ? gradients[kShapeBlock] : nullptr,
        nullptr,
        pose_conditioning ? &body_pose_gradient : nullptr);
    if (pose_conditioning) AddBodyPoseGradient(body_pose_gradient, gradients);
  }
  if (!wanted.root()) return;
  const Eigen::Matrix3Xd upstream =
      forward.spatial_gradients * value_gradient.row(0).asDiagonal();
  if (wanted.pose()) {
    AddPoseGradient(
        RootPoseGradient(
            roots.linearizations, upstream, *forward.frame.bone_jacobians),
        wanted,
        gradients);
  }
  if (wanted.block[kSkinningBlock]) {
    SkinningBackward(model,
                     parameters[kSkinningBlock],
                     roots.canonical,
                     SkinningOutputGradients(roots.linearizations, upstream),
                     gradients[kSkinningBlock]);
  }
}

// The forward pass of both SDF terms over [begin, end) and their residuals
// r_s = weight (SDF(x_s) - target_s) (targets empty for 0; 0 for a sample
// without a root); returns the number of samples without a root.
int SdfForward(const DeformedAvatarModel& model,
               const Eigen::Matrix3Xd& points,
               const Eigen::VectorXd& targets,
               double weight,
               double const* const* parameters,
               int begin,
               int end,
               const WantedGradients& wanted,
               DeformedForward* forward,
               double* residuals) {
  const int count = end - begin;
  RunForward(model, points, parameters, begin, end, wanted, false, forward);
  Eigen::Map<Eigen::VectorXd> r(residuals, count);
  r.setZero();
  const Roots& roots = forward->roots;
  for (int m = 0; m < roots.size(); ++m) {
    const int s = roots.sample[m];
    const double target = targets.size() > 0 ? targets[begin + s] : 0.0;
    r[s] = weight * (forward->values(0, m) - target);
  }
  return count - roots.size();
}

// Shortest |sum_i w_i R_i grad f| that still has a direction.
constexpr double kMinNormalLength = 1e-12;

Eigen::Matrix3d BlendedRotation(const Vector24d& weights,
                                const BoneTransforms<double>& bones) {
  Eigen::Matrix3d blended = Eigen::Matrix3d::Zero();
  for (int i = 0; i < kNumJoints; ++i) {
    blended += weights[i] * bones[i].leftCols<3>();
  }
  return blended;
}

}  // namespace

void CheckDeformedAvatarModel(const DeformedAvatarModel& model) {
  CHECK(model.shape != nullptr) << "DeformedAvatarModel without shape network";
  CHECK(model.skinning != nullptr)
      << "DeformedAvatarModel without skinning network";
  CHECK(model.skeleton != nullptr) << "DeformedAvatarModel without skeleton";
  CHECK_EQ(model.skinning->num_bones(), kNumJoints);
  CHECK_GE(model.newton_steps, 0);
}

Eigen::Matrix3Xd CanonicalCorrespondences(const DeformedAvatarModel& model,
                                          double const* const* parameters,
                                          const Eigen::Matrix3Xd& points) {
  CheckDeformedAvatarModel(model);
  const Frame frame = MakeFrame(model, parameters, false);
  const NetworkSkinningField field(*model.skinning, parameters[kSkinningBlock]);
  return FindRoots(model, parameters[kShapeBlock], field, frame, points)
      .canonical;
}

DeformedSdfTerm::DeformedSdfTerm(const DeformedAvatarModel& model,
                                 Eigen::Matrix3Xd points,
                                 Eigen::VectorXd targets,
                                 double weight)
    : DeformedTerm(model, std::move(points), weight),
      targets_(std::move(targets)) {}

bool DeformedSdfTerm::Run(double const* const* parameters,
                          const SampleRange& range) const {
  const int count = range.count();
  const WantedGradients wanted = Wanted(range);
  DeformedForward forward;
  set_num_without_root(SdfForward(model_,
                                  points_,
                                  targets_,
                                  weight_,
                                  parameters,
                                  range.begin,
                                  range.end,
                                  wanted,
                                  &forward,
                                  range.residuals));
  std::vector<double> storage;
  const double* weights = range.ResolveWeights(count, &storage);
  if (weights != nullptr && wanted.any()) {
    SdfBackward(model_, parameters, weight_, weights, forward, range.gradients);
  }
  return Eigen::Map<const Eigen::VectorXd>(range.residuals, count).allFinite();
}

// Per-sample rows for the pose (72) and translation (3) blocks in one batched
// pass: d r_s = weight (grad f(x_c*)^T dx_c*/d(pose, t) + d f / d(body pose)).
// The pose-conditioning part needs per-sample pose gradients, so the shape
// network runs once more with the pose repeated per root.
bool DeformedSdfTerm::EvaluateJacobians(double const* const* parameters,
                                        int begin,
                                        int end,
                                        double* residuals,
                                        double* const* jacobians) const {
  if (jacobians[kShapeBlock] != nullptr ||
      jacobians[kSkinningBlock] != nullptr) {
    return ResidualTerm::EvaluateJacobians(
        parameters, begin, end, residuals, jacobians);
  }
  const int count = end - begin;
  WantedGradients wanted;
  wanted.block[kPoseBlock] = jacobians[kPoseBlock] != nullptr;
  wanted.block[kTranslationBlock] = jacobians[kTranslationBlock] != nullptr;
  DeformedForward forward;
  set_num_without_root(SdfForward(model_,
                                  points_,
                                  targets_,
                                  weight_,
                                  parameters,
                                  begin,
                                  end,
                                  wanted,
                                  &forward,
                                  residuals));
  const Eigen::Map<const Eigen::VectorXd> r(residuals, count);
  const Roots& roots = forward.roots;
  if (!wanted.pose() || roots.size() == 0) return r.allFinite();

  Eigen::MatrixXd body_pose_rows;  // 69 x M: d f / d(body pose) per root.
  if (wanted.block[kPoseBlock] && forward.frame.body_pose.size() > 0) {
    const Eigen::MatrixXd repeated =
        forward.frame.body_pose.replicate(1, roots.size());
    ShapeNetwork::Workspace workspace;
    Eigen::MatrixXd values;
    model_.shape->Values(parameters[kShapeBlock],
                         roots.canonical,
                         repeated,
                         &values,
                         &workspace);
    model_.shape->Backward(parameters[kShapeBlock],
                           workspace,
                           Eigen::MatrixXd::Ones(1, roots.size()),
                           Eigen::MatrixXd(),
                           nullptr,
                           nullptr,
                           &body_pose_rows);
  }
  ParallelFor(0, roots.size(), [&](int64_t m) {
    const int s = roots.sample[m];
    const Eigen::Matrix<double, 1, kNumPoseVariables> row =
        weight_ * forward.spatial_gradients.col(m).transpose() *
        RootPoseJacobian(roots.linearizations[m],
                         *forward.frame.bone_jacobians);
    if (jacobians[kPoseBlock] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 1, kNumPoseParameters>> pose_row(
          jacobians[kPoseBlock] + static_cast<size_t>(s) * kNumPoseParameters);
      pose_row = row.head<kNumPoseParameters>();
      if (body_pose_rows.size() > 0) {
        pose_row.tail<kBodyPoseDim>() +=
            weight_ * body_pose_rows.col(m).transpose();
      }
    }
    if (jacobians[kTranslationBlock] != nullptr) {
      Eigen::Map<Eigen::Matrix<double, 1, 3>>(jacobians[kTranslationBlock] +
                                              3 * static_cast<size_t>(s)) =
          row.tail<3>();
    }
  });
  return r.allFinite();
}

OnSurfaceSdfTerm::OnSurfaceSdfTerm(const DeformedAvatarModel& model,
                                   Eigen::Matrix3Xd points,
                                   double weight)
    : DeformedSdfTerm(model, std::move(points), Eigen::VectorXd(), weight) {}

OffSurfaceSdfTerm::OffSurfaceSdfTerm(const DeformedAvatarModel& model,
                                     Eigen::Matrix3Xd points,
                                     Eigen::VectorXd body_sdf,
                                     double weight)
    : DeformedSdfTerm(model, std::move(points), std::move(body_sdf), weight) {
  PINA_INPUT_CHECK(targets().size() == points_.cols(),
                   "OffSurfaceSdfTerm expects one body SDF value per point: ",
                   points_.cols(),
                   " points, ",
                   targets().size(),
                   " values");
}

SurfaceNormalTerm::SurfaceNormalTerm(const DeformedAvatarModel& model,
                                     Eigen::Matrix3Xd points,
                                     Eigen::Matrix3Xd observed_normals,
                                     double weight)
    : DeformedTerm(model, std::move(points), weight),
      observed_normals_(std::move(observed_normals)) {
  PINA_INPUT_CHECK(observed_normals_.cols() == points_.cols(),
                   "SurfaceNormalTerm expects one observed normal per point: ",
                   points_.cols(),
                   " points, ",
                   observed_normals_.cols(),
                   " normals");
}

// n_d = m / |m|, m = A u with A = sum_i w_i(x_c*) R_i and u = grad f(x_c*).
// VJP with dL/dn_d = -weight rw_s (AccumulateNormalGradients):
//   R_i directly             -> bone gradients (pose, translation),
//   dL/du                    -> shape weights, pose conditioning and
//                               H^T dL/du (the Hessian of f) at x_c*,
//   dL/dw (x_c* fixed)       -> skinning weights, and (dw/dx_c)^T dL/dw at
//   x_c*,
// and the two x_c* parts, pulled through the root, again into pose,
// translation and skinning weights.
bool SurfaceNormalTerm::Run(double const* const* parameters,
                            const SampleRange& range) const {
  const int begin = range.begin;
  const int count = range.count();
  double* const* gradients = range.gradients;
  const WantedGradients wanted = Wanted(range);
  DeformedForward forward;
  RunForward(
      model_, points_, parameters, begin, range.end, wanted, true, &forward);
  const Roots& roots = forward.roots;
  const int m_count = roots.size();
  const BoneTransforms<double>& bones = forward.frame.bones;

  Eigen::Map<Eigen::Matrix3Xd> r(range.residuals, 3, count);
  r.setZero();
  // Roots whose blended normal has no direction count as roots without one.
  std::vector<bool> usable(m_count, false);
  int without_root = count;
  for (int m = 0; m < m_count; ++m) {
    const Eigen::Vector3d blended =
        BlendedRotation(roots.linearizations[m].weights, bones) *
        forward.spatial_gradients.col(m);
    const double length = blended.norm();
    if (!(length > kMinNormalLength)) continue;
    usable[m] = true;
    --without_root;
    const int s = roots.sample[m];
    r.col(s) = weight_ * (observed_normals_.col(begin + s) - blended / length);
  }
  set_num_without_root(without_root);

  std::vector<double> storage;
  const double* weights =
      range.ResolveWeights(static_cast<size_t>(3) * count, &storage);
  if (weights == nullptr || !wanted.any() || m_count == 0) {
    return r.allFinite();
  }

  BoneGradients bone_gradients = ZeroBoneGradients();
  Eigen::MatrixXd normal_gradient = Eigen::MatrixXd::Zero(3, m_count);  // dL/du
  Eigen::MatrixXd weight_gradient =
      Eigen::MatrixXd::Zero(kNumJoints, m_count);  // dL/dw, x_c* fixed.
  for (int m = 0; m < m_count; ++m) {
    if (!usable[m]) continue;
    const Eigen::Vector3d upstream =
        -weight_ *
        Eigen::Map<const Eigen::Vector3d>(weights + 3 * roots.sample[m]);
    Vector24d d_weights;
    // head<3>: a fixed-size target, so that Eigen does not compile an
    // 8-double packet path for the 3-row column (GCC 12 warns about it with
    // -Warray-bounds although it never runs).
    normal_gradient.col(m).head<3>() =
        AccumulateNormalGradients(forward.spatial_gradients.col(m),
                                  roots.linearizations[m].weights,
                                  bones,
                                  upstream,
                                  wanted.pose() ? &bone_gradients : nullptr,
                                  &d_weights);
    weight_gradient.col(m) = d_weights;
  }

  const bool pose_conditioning =
      wanted.block[kPoseBlock] && forward.frame.body_pose.size() > 0;
  Eigen::MatrixXd point_gradient, body_pose_gradient;
  if (wanted.block[kShapeBlock] || pose_conditioning || wanted.root()) {
    model_.shape->Backward(
        parameters[kShapeBlock],
        forward.shape_workspace,
        Eigen::MatrixXd::Zero(1, m_count),
        normal_gradient,
        wanted.block[kShapeBlock] ? gradients[kShapeBlock] : nullptr,
        wanted.root() ? &point_gradient : nullptr,
        pose_conditioning ? &body_pose_gradient : nullptr);
    if (pose_conditioning) AddBodyPoseGradient(body_pose_gradient, gradients);
  }
  if (!wanted.root()) return r.allFinite();

  // dL/dx_c* = H^T dL/du + (dw/dx_c)^T dL/dw, from the skinning pass that the
  // backward into its weights needs anyway.
  SkinningNetwork::Workspace skinning_workspace;
  Eigen::MatrixXd skinning_weights, skinning_jacobians;
  model_.skinning->WeightsAndJacobians(parameters[kSkinningBlock],
                                       roots.canonical,
                                       &skinning_weights,
                                       &skinning_jacobians,
                                       &skinning_workspace);
  Eigen::Matrix3Xd root_gradient = point_gradient;
  for (int m = 0; m < m_count; ++m) {
    root_gradient.col(m) +=
        skinning_jacobians.middleCols<3>(3 * m).transpose() *
        weight_gradient.col(m);
  }
  if (wanted.pose()) {
    for (int m = 0; m < m_count; ++m) {
      AccumulateRootBoneGradients(
          roots.linearizations[m], root_gradient.col(m), &bone_gradients);
    }
    AddPoseGradient(
        PoseGradientFromBones(bone_gradients, *forward.frame.bone_jacobians),
        wanted,
        gradients);
  }
  if (wanted.block[kSkinningBlock]) {
    const Eigen::MatrixXd skinning_output_gradient =
        SkinningOutputGradients(roots.linearizations, root_gradient) +
        weight_gradient;
    model_.skinning->Backward(parameters[kSkinningBlock],
                              skinning_workspace,
                              skinning_output_gradient,
                              Eigen::MatrixXd(),
                              gradients[kSkinningBlock],
                              nullptr);
  }
  return r.allFinite();
}

}  // namespace pina
