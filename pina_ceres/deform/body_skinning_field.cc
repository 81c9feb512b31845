// The body-derived smooth skinning field: Wendland-kernel blend of vertex
// weights over a hash grid, with a background softmax.
#include "pina_ceres/deform/body_skinning_field.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <numeric>

#include "pina_ceres/util/error.h"

namespace pina {

namespace {

// Bones without vertices get this background logit: exp() underflows to 0.
constexpr double kAbsentBoneLogit = -1e3;

}  // namespace

BodySkinningField::BodySkinningField(const Eigen::MatrixXd& canonical_vertices,
                                     const Eigen::MatrixXd& vertex_weights,
                                     const BodySkinningFieldOptions& options)
    : options_(options) {
  const Eigen::Index num_vertices = canonical_vertices.rows();
  PINA_INPUT_CHECK(num_vertices > 0 && canonical_vertices.cols() == 3,
                   "BodySkinningField expects V x 3 vertices, got ",
                   canonical_vertices.rows(),
                   " x ",
                   canonical_vertices.cols());
  PINA_INPUT_CHECK(vertex_weights.rows() == num_vertices &&
                       vertex_weights.cols() == kNumJoints,
                   "BodySkinningField expects ",
                   num_vertices,
                   " x ",
                   kNumJoints,
                   " vertex weights, got ",
                   vertex_weights.rows(),
                   " x ",
                   vertex_weights.cols());
  PINA_INPUT_CHECK(options.radius > 0.0 && options.background_weight > 0.0 &&
                       options.background_sigma > 0.0,
                   "BodySkinningField radius, background weight and sigma "
                   "must be positive");

  // Bone centroids for the background.
  const Eigen::Matrix<double, 1, kNumJoints> bone_mass =
      vertex_weights.colwise().sum();
  for (int i = 0; i < kNumJoints; ++i) {
    if (bone_mass[i] > 1e-9) {
      bone_centroids_.col(i) =
          (canonical_vertices.transpose() * vertex_weights.col(i)) /
          bone_mass[i];
      background_logits_[i] = 0.0;
    } else {
      bone_centroids_.col(i) = canonical_vertices.colwise().mean().transpose();
      background_logits_[i] = kAbsentBoneLogit;
    }
  }

  // Hash grid with cells of size `radius`: a query only visits the 27 cells
  // around its own.
  const double cell = options.radius;
  const Eigen::Vector3d lo =
      canonical_vertices.colwise().minCoeff().transpose();
  const Eigen::Vector3d hi =
      canonical_vertices.colwise().maxCoeff().transpose();
  cell_origin_ = lo;
  cell_dims_ = (((hi - lo) / cell).array().floor().cast<int>() + 1).matrix();
  const int num_cells = cell_dims_.prod();
  std::vector<int> vertex_cell(num_vertices);
  std::vector<int> cell_count(num_cells, 0);
  for (Eigen::Index v = 0; v < num_vertices; ++v) {
    Eigen::Vector3i c = ((canonical_vertices.row(v).transpose() - lo) / cell)
                            .array()
                            .floor()
                            .cast<int>();
    c = c.cwiseMax(0).cwiseMin(cell_dims_ - Eigen::Vector3i::Ones());
    vertex_cell[v] = c.x() + cell_dims_.x() * (c.y() + cell_dims_.y() * c.z());
    ++cell_count[vertex_cell[v]];
  }
  cell_start_.assign(num_cells + 1, 0);
  std::partial_sum(
      cell_count.begin(), cell_count.end(), cell_start_.begin() + 1);
  std::vector<int> order(num_vertices);
  std::vector<int> fill(cell_start_.begin(), cell_start_.end() - 1);
  for (Eigen::Index v = 0; v < num_vertices; ++v) {
    order[fill[vertex_cell[v]]++] = static_cast<int>(v);
  }
  sorted_vertices_.resize(3, num_vertices);
  weight_start_.assign(1, 0);
  for (Eigen::Index s = 0; s < num_vertices; ++s) {
    const int v = order[s];
    sorted_vertices_.col(s) = canonical_vertices.row(v).transpose();
    double kept = 0.0;
    for (int i = 0; i < kNumJoints; ++i) {
      if (vertex_weights(v, i) >= options.min_vertex_weight) {
        kept += vertex_weights(v, i);
      }
    }
    PINA_INPUT_CHECK(kept > 0.0,
                     "vertex ",
                     v,
                     " has no skinning weight above ",
                     options.min_vertex_weight);
    for (int i = 0; i < kNumJoints; ++i) {
      if (vertex_weights(v, i) >= options.min_vertex_weight) {
        weight_bone_.push_back(i);
        weight_value_.push_back(vertex_weights(v, i) / kept);
      }
    }
    weight_start_.push_back(static_cast<int>(weight_bone_.size()));
  }
}

BodySkinningField BodySkinningField::FromBody(
    const BodyPoser& poser,
    const CanonicalSkeleton& skeleton,
    const BodySkinningFieldOptions& options) {
  const Eigen::MatrixXd canonical =
      poser.PoseVertices(skeleton.canonical_pose(), Eigen::Vector3d::Zero());
  return BodySkinningField(canonical, poser.model().skinning_weights, options);
}

void BodySkinningField::Evaluate(
    const Eigen::Ref<const Eigen::Matrix3Xd>& points,
    Eigen::MatrixXd* weights,
    Eigen::MatrixXd* gradients) const {
  CHECK(weights != nullptr);
  using Vector24 = Eigen::Matrix<double, kNumJoints, 1>;
  using Matrix3x24 = Eigen::Matrix<double, 3, kNumJoints>;
  const Eigen::Index n = points.cols();
  weights->resize(kNumJoints, n);
  if (gradients != nullptr) gradients->resize(kNumWeightGradientRows, n);
  const double h = options_.radius;
  const double h2 = h * h;
  const double lambda = options_.background_weight;
  const double inverse_background_variance =
      1.0 / (options_.background_sigma * options_.background_sigma);
  for (Eigen::Index p = 0; p < n; ++p) {
    const Eigen::Vector3d x = points.col(p);
    // Background softmax b(x) and its gradient.
    Vector24 logit;
    for (int i = 0; i < kNumJoints; ++i) {
      logit[i] = background_logits_[i] -
                 0.5 * inverse_background_variance *
                     (x - bone_centroids_.col(i)).squaredNorm();
    }
    const Vector24 e = (logit.array() - logit.maxCoeff()).exp();
    const Vector24 b = e / e.sum();
    Vector24 numerator = lambda * b;
    double denominator = lambda;
    Matrix3x24 numerator_gradient;
    Eigen::Vector3d denominator_gradient = Eigen::Vector3d::Zero();
    if (gradients != nullptr) {
      Matrix3x24 g;
      for (int i = 0; i < kNumJoints; ++i) {
        g.col(i) = -inverse_background_variance * (x - bone_centroids_.col(i));
      }
      const Eigen::Vector3d mean = g * b;
      g.colwise() -= mean;
      numerator_gradient = lambda * g * b.asDiagonal();
    }
    // Kernel sum over the vertices of the 27 neighbouring cells.
    const Eigen::Vector3d u = (x - cell_origin_) / h;
    Eigen::Vector3i c0, c1;
    bool any = true;
    for (int a = 0; a < 3; ++a) {
      const double f = std::floor(u[a]);
      // Far outside the vertex box: no vertex within the radius.
      if (!(f >= -1.0 && f <= cell_dims_[a])) {
        any = false;
        break;
      }
      const int ci = static_cast<int>(f);
      c0[a] = std::max(ci - 1, 0);
      c1[a] = std::min(ci + 1, cell_dims_[a] - 1);
    }
    if (any) {
      for (int cz = c0.z(); cz <= c1.z(); ++cz) {
        for (int cy = c0.y(); cy <= c1.y(); ++cy) {
          const int row = cell_dims_.x() * (cy + cell_dims_.y() * cz);
          const int begin = cell_start_[row + c0.x()];
          const int end = cell_start_[row + c1.x() + 1];
          for (int s = begin; s < end; ++s) {
            const Eigen::Vector3d d = x - sorted_vertices_.col(s);
            const double r2 = d.squaredNorm();
            if (r2 >= h2) continue;
            const double q = std::sqrt(r2) / h;
            const double one_minus_q = 1.0 - q;
            const double one_minus_q3 = one_minus_q * one_minus_q * one_minus_q;
            // Wendland C2: phi = (1 - q)^4 (4 q + 1), phi'(r) / r = -20 (1 -
            // q)^3 / h^2.
            const double phi = one_minus_q3 * one_minus_q * (4.0 * q + 1.0);
            denominator += phi;
            for (int k = weight_start_[s]; k < weight_start_[s + 1]; ++k) {
              numerator[weight_bone_[k]] += phi * weight_value_[k];
            }
            if (gradients != nullptr) {
              const Eigen::Vector3d grad_phi = (-20.0 * one_minus_q3 / h2) * d;
              denominator_gradient += grad_phi;
              for (int k = weight_start_[s]; k < weight_start_[s + 1]; ++k) {
                numerator_gradient.col(weight_bone_[k]) +=
                    weight_value_[k] * grad_phi;
              }
            }
          }
        }
      }
    }
    const Vector24 w = numerator / denominator;
    weights->col(p) = w;
    if (gradients != nullptr) {
      // grad (N_i / D) = (grad N_i - w_i grad D) / D.
      Eigen::Map<Matrix3x24>(gradients->col(p).data()) =
          (numerator_gradient - denominator_gradient * w.transpose()) /
          denominator;
    }
  }
}

}  // namespace pina
