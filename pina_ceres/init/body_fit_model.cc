#include "pina_ceres/init/body_fit_model.h"

#include <ceres/jet.h>
#include <glog/logging.h>

#include <algorithm>
#include <cstring>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

using Jet = ceres::Jet<double, kFitParameters>;

}  // namespace

BodyFitModel::BodyFitModel(const BodyModel& model) : model_(model) {
  num_active_betas_ = std::min(kFitBetas, model.num_betas());
  const int num_vertices = model.num_vertices();
  template_vertices_.resize(num_vertices);
  shape_directions_.assign(num_vertices,
                           Eigen::Matrix<double, 3, kFitBetas>::Zero());
  weights_.resize(num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    template_vertices_[v] = model.v_template.row(v).transpose();
    for (int b = 0; b < num_active_betas_; ++b) {
      for (int axis = 0; axis < 3; ++axis) {
        shape_directions_[v](axis, b) = model.shapedirs(3 * v + axis, b);
      }
    }
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const double weight = model.skinning_weights(v, joint);
      if (weight != 0.0) weights_[v].emplace_back(joint, weight);
    }
  }
  static_assert(kNumJoints <= 32, "a chain is a 32-bit mask");
  for (int joint = 0; joint < kNumJoints; ++joint) {
    for (int a = joint; a >= 0; a = a > 0 ? model.parents[a] : -1) {
      chains_[joint] |= uint32_t{1} << a;
    }
  }
  template_joints_ = model.j_regressor * model.v_template;
  for (int b = 0; b < kFitBetas; ++b) {
    joint_shape_directions_[b].setZero();
    if (b >= num_active_betas_) continue;
    Eigen::MatrixXd direction(num_vertices, 3);
    for (int v = 0; v < num_vertices; ++v) {
      direction.row(v) = shape_directions_[v].col(b).transpose();
    }
    joint_shape_directions_[b] = model.j_regressor * direction;
  }
}

Eigen::Vector3d BodyFitModel::ShapedVertex(int v, const double* betas) const {
  return template_vertices_[v] +
         shape_directions_[v] *
             Eigen::Map<const Eigen::Matrix<double, kFitBetas, 1>>(betas);
}

bool BodyState::Matches(const double* pose,
                        const double* translation,
                        const double* betas) const {
  return std::memcmp(parameters.data(),
                     pose,
                     sizeof(double) * kNumPoseParameters) == 0 &&
         std::memcmp(parameters.data() + kFitTranslationOffset,
                     translation,
                     sizeof(double) * kFitTranslation) == 0 &&
         std::memcmp(parameters.data() + kFitBetasOffset,
                     betas,
                     sizeof(double) * kFitBetas) == 0;
}

namespace {

// Forward kinematics (ComputeBoneTransforms) with rest joints that depend on
// the betas (T = double or Jet): the bones' rotations and offsets, and the
// posed joints.
template <typename T>
void ForwardKinematics(const BodyFitModel& model,
                       const T* pose,
                       const T* translation,
                       const T* betas,
                       std::array<Eigen::Matrix<T, 3, 3>, kNumJoints>* rotation,
                       std::array<Eigen::Matrix<T, 3, 1>, kNumJoints>* offset,
                       std::array<Eigen::Matrix<T, 3, 1>, kNumJoints>* joint) {
  std::array<Eigen::Matrix<T, 3, 1>, kNumJoints> rest;
  for (int i = 0; i < kNumJoints; ++i) {
    for (int axis = 0; axis < 3; ++axis) {
      T value(model.template_joints()(i, axis));
      for (int b = 0; b < model.num_active_betas(); ++b) {
        value += model.joint_shape_directions()[b](i, axis) * betas[b];
      }
      rest[i][axis] = value;
    }
  }
  BoneTransforms<T> bones;
  ComputeBoneTransforms(model.model().parents, rest, pose, translation, &bones);
  for (int i = 0; i < kNumJoints; ++i) {
    (*rotation)[i] = bones[i].template leftCols<3>();
    (*offset)[i] = bones[i].col(3);
    (*joint)[i] = (*rotation)[i] * rest[i] + (*offset)[i];
  }
}

}  // namespace

void ComputeBodyState(const BodyFitModel& model,
                      const double* pose,
                      const double* translation,
                      const double* betas,
                      bool with_derivatives,
                      BodyState* state) {
  CHECK(state != nullptr);
  std::copy(pose, pose + kNumPoseParameters, state->parameters.begin());
  std::copy(translation,
            translation + kFitTranslation,
            state->parameters.begin() + kFitTranslationOffset);
  std::copy(
      betas, betas + kFitBetas, state->parameters.begin() + kFitBetasOffset);
  state->has_derivatives = with_derivatives;
  if (!with_derivatives) {
    std::array<Eigen::Matrix3d, kNumJoints> rotation;
    std::array<Eigen::Vector3d, kNumJoints> offset, joint;
    ForwardKinematics<double>(
        model, pose, translation, betas, &rotation, &offset, &joint);
    state->rotation = rotation;
    state->translation = offset;
    state->joint = joint;
    return;
  }
  std::array<Jet, kFitParameters> x;
  for (int k = 0; k < kFitParameters; ++k) {
    x[k] = Jet(state->parameters[k], k);
  }
  std::array<Eigen::Matrix<Jet, 3, 3>, kNumJoints> rotation;
  std::array<Eigen::Matrix<Jet, 3, 1>, kNumJoints> offset, joint;
  ForwardKinematics<Jet>(model,
                         x.data(),
                         x.data() + kFitTranslationOffset,
                         x.data() + kFitBetasOffset,
                         &rotation,
                         &offset,
                         &joint);
  for (int i = 0; i < kNumJoints; ++i) {
    for (int r = 0; r < 3; ++r) {
      for (int c = 0; c < 3; ++c) {
        state->rotation[i](r, c) = rotation[i](r, c).a;
        state->transform_jacobian[i].row(3 * r + c) = rotation[i](r, c).v;
      }
      state->translation[i][r] = offset[i][r].a;
      state->transform_jacobian[i].row(9 + r) = offset[i][r].v;
      state->joint[i][r] = joint[i][r].a;
      state->joint_jacobian[i].row(r) = joint[i][r].v;
    }
  }
}

std::vector<Eigen::Vector3d> PosedVertices(const BodyFitModel& model,
                                           const BodyState& state) {
  std::vector<Eigen::Vector3d> vertices(model.num_vertices());
  for (int v = 0; v < model.num_vertices(); ++v) {
    const Eigen::Vector3d rest = model.ShapedVertex(v, state.betas());
    Eigen::Vector3d posed = Eigen::Vector3d::Zero();
    for (const auto& [joint, weight] : model.Weights(v)) {
      posed +=
          weight * (state.rotation[joint] * rest + state.translation[joint]);
    }
    vertices[v] = posed;
  }
  return vertices;
}

BodyPoint BodyPoint::Vertex(const BodyFitModel& model, int vertex) {
  return OnTriangle(
      model, Eigen::Vector3i(vertex, vertex, vertex), Eigen::Vector3d(1, 0, 0));
}

BodyPoint BodyPoint::OnTriangle(const BodyFitModel& model,
                                const Eigen::Vector3i& vertices,
                                const Eigen::Vector3d& barycentric) {
  BodyPoint point;
  std::array<int, kNumJoints> slot;
  slot.fill(-1);
  for (int k = 0; k < 3; ++k) {
    if (barycentric[k] == 0.0) continue;
    const int v = vertices[k];
    CHECK_GE(v, 0);
    CHECK_LT(v, model.num_vertices());
    for (const auto& [joint, weight] : model.Weights(v)) {
      if (slot[joint] < 0) {
        slot[joint] = static_cast<int>(point.terms_.size());
        Term term;
        term.joint = joint;
        term.chain = model.Chain(joint);
        term.weight = 0;
        term.rest_point.setZero();
        term.shape.setZero();
        point.terms_.push_back(term);
      }
      Term& term = point.terms_[slot[joint]];
      const double w = barycentric[k] * weight;
      term.weight += w;
      term.rest_point += w * model.TemplateVertex(v);
      term.shape += w * model.ShapeDirections(v);
    }
  }
  return point;
}

BodyPoint BodyPoint::JointMix(
    const std::vector<std::pair<int, double>>& joints) {
  BodyPoint point;
  for (const auto& [joint, weight] : joints) {
    CHECK_GE(joint, 0);
    CHECK_LT(joint, kNumJoints);
  }
  point.joint_terms_ = joints;
  return point;
}

uint32_t BodyPoint::Chain(const BodyFitModel& model) const {
  uint32_t chain = 0;
  for (const Term& term : terms_) chain |= term.chain;
  for (const auto& [joint, weight] : joint_terms_) chain |= model.Chain(joint);
  return chain;
}

void BodyPoint::Evaluate(const BodyState& state,
                         Eigen::Vector3d* position,
                         FitJacobian* jacobian) const {
  CHECK(jacobian == nullptr || state.has_derivatives);
  position->setZero();
  if (jacobian != nullptr) jacobian->setZero();
  for (const auto& [joint, weight] : joint_terms_) {
    *position += weight * state.joint[joint];
    if (jacobian != nullptr) *jacobian += weight * state.joint_jacobian[joint];
  }
  if (terms_.empty()) return;
  const Eigen::Map<const Eigen::Matrix<double, kFitBetas, 1>> betas(
      state.betas());
  Eigen::Matrix<double, 3, kFitBetas> shape_jacobian =
      Eigen::Matrix<double, 3, kFitBetas>::Zero();
  for (const Term& term : terms_) {
    const Eigen::Vector3d m = term.rest_point + term.shape * betas;
    const Eigen::Matrix3d& rotation = state.rotation[term.joint];
    *position += rotation * m + term.weight * state.translation[term.joint];
    if (jacobian == nullptr) continue;
    // The bone's derivative is zero but for the pose of its chain, the
    // translation and the betas (columns past the pose, contiguous).
    const auto& dg = state.transform_jacobian[term.joint];
    const auto accumulate = [&](int begin, auto count) {
      for (int r = 0; r < 3; ++r) {
        jacobian->row(r).segment(begin, count) +=
            m[0] * dg.row(3 * r).segment(begin, count) +
            m[1] * dg.row(3 * r + 1).segment(begin, count) +
            m[2] * dg.row(3 * r + 2).segment(begin, count) +
            term.weight * dg.row(9 + r).segment(begin, count);
      }
    };
    for (uint32_t chain = term.chain; chain != 0; chain &= chain - 1) {
      accumulate(3 * __builtin_ctz(chain), Eigen::fix<3>);
    }
    accumulate(kFitTranslationOffset, Eigen::fix<kFitTranslation + kFitBetas>);
    shape_jacobian += rotation * term.shape;
  }
  if (jacobian != nullptr) {
    jacobian->template block<3, kFitBetas>(0, kFitBetasOffset) +=
        shape_jacobian;
  }
}

int BodyStateCache::AddFrame(const double* pose,
                             const double* translation,
                             const double* betas) {
  Entry entry;
  entry.pose = pose;
  entry.translation = translation;
  entry.betas = betas;
  ComputeBodyState(model_, pose, translation, betas, false, &entry.state);
  entries_.push_back(std::move(entry));
  return static_cast<int>(entries_.size()) - 1;
}

void BodyStateCache::PrepareForEvaluation(bool evaluate_jacobians,
                                          bool new_evaluation_point) {
  // One frame's forward kinematics with Jets is a few hundred microseconds;
  // a joint fit has one entry per frame.
  ParallelFor(0, static_cast<int64_t>(entries_.size()), [&](int64_t e) {
    Entry& entry = entries_[e];
    // Ceres writes the evaluation point into the blocks before calling us, so
    // comparing them also covers new_evaluation_point.
    const bool stale =
        !entry.state.Matches(entry.pose, entry.translation, entry.betas);
    if (stale || (evaluate_jacobians && !entry.state.has_derivatives)) {
      ComputeBodyState(model_,
                       entry.pose,
                       entry.translation,
                       entry.betas,
                       evaluate_jacobians,
                       &entry.state);
    }
  });
}

}  // namespace pina
