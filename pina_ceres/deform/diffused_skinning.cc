// The harmonic extension of the body's skinning weights: Dirichlet nodes from
// closest points, coarse-to-fine matrix-free conjugate gradients.
#include "pina_ceres/deform/diffused_skinning.h"

#include <glog/logging.h>

#include <algorithm>
#include <chrono>
#include <cmath>

#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/geometry/triangle.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/math.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// The body's weights at the closest point to `query` (barycentric blend of
// the closest triangle's vertex weights).
Eigen::Matrix<double, kNumJoints, 1> ClosestPointWeights(
    const TriangleMesh& mesh,
    const Eigen::MatrixXd& vertex_weights,
    const MeshDistanceField& distance,
    const Eigen::Vector3d& query) {
  const MeshDistanceField::Closest closest = distance.ClosestPoint(query);
  const Eigen::Vector3i& face = mesh.faces[closest.face];
  const Eigen::Vector3d barycentric =
      BarycentricCoordinates(closest.point,
                             mesh.vertices[face[0]],
                             mesh.vertices[face[1]],
                             mesh.vertices[face[2]]);
  Eigen::Matrix<double, kNumJoints, 1> weights =
      Eigen::Matrix<double, kNumJoints, 1>::Zero();
  for (int corner = 0; corner < 3; ++corner) {
    weights +=
        barycentric[corner] * vertex_weights.row(face[corner]).transpose();
  }
  return weights;
}

// The Laplace problem on one lattice: which nodes are fixed, their values,
// and the free nodes' (screened) graph Laplacian L_ff (degree, plus the
// screening, minus free neighbours) and
// right-hand side -L_fd w_d (the sum of the fixed neighbours' values).
struct LaplaceProblem {
  GridLattice lattice;
  std::vector<int> free_index;       // Per node: index among free nodes or -1.
  std::vector<int64_t> free_nodes;   // Per free node: its node.
  Eigen::MatrixXd values;            // 24 x nodes (fixed: Dirichlet values).
  Eigen::VectorXd degree;            // Per free node.
  std::vector<int> neighbour_start;  // CSR of free neighbours.
  std::vector<int> neighbours;
  Eigen::MatrixXd rhs;  // 24 x free nodes.

  int num_free() const { return static_cast<int>(free_nodes.size()); }

  // y = L_ff x for 24 x free-node matrices.
  void Apply(const Eigen::MatrixXd& x, Eigen::MatrixXd* y) const {
    y->resize(x.rows(), x.cols());
    ParallelFor(0, num_free(), [&](int64_t m) {
      y->col(m) = degree[m] * x.col(m);
      for (int e = neighbour_start[m]; e < neighbour_start[m + 1]; ++e) {
        y->col(m) -= x.col(neighbours[e]);
      }
    });
  }
};

LaplaceProblem MakeProblem(const GridLattice& lattice,
                           double decay_length,
                           const TriangleMesh& mesh,
                           const Eigen::MatrixXd& vertex_weights,
                           const MeshDistanceField& distance) {
  LaplaceProblem problem;
  problem.lattice = lattice;
  const int64_t num_nodes = lattice.num_nodes();
  std::vector<Eigen::Vector3d> positions(num_nodes);
  for (int64_t n = 0; n < num_nodes; ++n) {
    positions[n] = lattice.NodePosition(n);
  }
  std::vector<double> sdf;
  distance.SignedDistances(positions, &sdf);
  // Every lattice edge that crosses the surface has an end within half a
  // spacing of it: those ends and the inside form a closed wall.
  const double band = 0.5 * lattice.spacing.maxCoeff();
  problem.free_index.assign(num_nodes, -1);
  std::vector<int64_t> fixed_nodes;
  for (int64_t n = 0; n < num_nodes; ++n) {
    if (sdf[n] < band) {
      fixed_nodes.push_back(n);
    } else {
      problem.free_index[n] = static_cast<int>(problem.free_nodes.size());
      problem.free_nodes.push_back(n);
    }
  }
  problem.values = Eigen::MatrixXd::Zero(kNumJoints, num_nodes);
  ParallelFor(0, static_cast<int64_t>(fixed_nodes.size()), [&](int64_t i) {
    const int64_t n = fixed_nodes[i];
    problem.values.col(n) =
        ClosestPointWeights(mesh, vertex_weights, distance, positions[n]);
  });

  const int num_free = problem.num_free();
  problem.degree.resize(num_free);
  problem.rhs = Eigen::MatrixXd::Zero(kNumJoints, num_free);
  problem.neighbour_start.assign(1, 0);
  // The screening term, in units of the lattice's Laplacian: h^2 / l^2.
  const double h = lattice.spacing.maxCoeff();
  const double screening =
      decay_length > 0.0 ? (h * h) / (decay_length * decay_length) : 0.0;
  const Eigen::Vector3i& dims = lattice.dims;
  const int64_t strides[3] = {
      1, dims.x(), static_cast<int64_t>(dims.x()) * dims.y()};
  for (int m = 0; m < num_free; ++m) {
    const int64_t n = problem.free_nodes[m];
    const int64_t ijk[3] = {
        n % dims.x(), (n / dims.x()) % dims.y(), n / strides[2]};
    int degree = 0;
    for (int a = 0; a < 3; ++a) {
      for (int step : {-1, 1}) {
        const int64_t c = ijk[a] + step;
        if (c < 0 || c >= dims[a]) continue;  // Reflecting box face.
        ++degree;
        const int64_t neighbour = n + step * strides[a];
        if (problem.free_index[neighbour] >= 0) {
          problem.neighbours.push_back(problem.free_index[neighbour]);
        } else {
          problem.rhs.col(m) += problem.values.col(neighbour);
        }
      }
    }
    problem.degree[m] = degree + screening;
    problem.neighbour_start.push_back(
        static_cast<int>(problem.neighbours.size()));
  }
  return problem;
}

using Vector24 = Eigen::Matrix<double, kNumJoints, 1>;

// Sums of per-node 24-vectors over the free nodes, in a fixed number of
// chunks (the result does not depend on the thread count): body(m, &sum)
// adds node m's term.
template <typename Body>
Vector24 ReduceNodes(int num_nodes, const Body& body) {
  constexpr int kChunks = 64;
  std::vector<Vector24> partial(kChunks, Vector24::Zero());
  ParallelFor(0, kChunks, [&](int64_t chunk) {
    const int begin = static_cast<int>(int64_t{num_nodes} * chunk / kChunks);
    const int end =
        static_cast<int>(int64_t{num_nodes} * (chunk + 1) / kChunks);
    for (int m = begin; m < end; ++m) body(m, &partial[chunk]);
  });
  Vector24 sum = Vector24::Zero();
  for (const Vector24& p : partial) sum += p;
  return sum;
}

// Conjugate gradients for L_ff x = rhs, one independent recurrence per bone
// (row), Jacobi-preconditioned (z = r / degree), from `x`. The vector
// operations are fused into three passes over the nodes per iteration (the
// solve is memory bound). Returns the iterations taken and writes the final
// relative residual.
int SolveConjugateGradients(const LaplaceProblem& problem,
                            const DiffusedSkinningOptions& options,
                            Eigen::MatrixXd* x,
                            double* relative_residual) {
  using Map24 = Eigen::Map<Vector24>;
  const int n = problem.num_free();
  const double rhs_norm = problem.rhs.norm();
  Eigen::MatrixXd r(kNumJoints, n), p(kNumJoints, n), ap(kNumJoints, n);
  problem.Apply(*x, &ap);
  Vector24 rz = ReduceNodes(n, [&](int m, Vector24* sum) {
    Map24 rm(r.col(m).data());
    rm = problem.rhs.col(m) - ap.col(m);
    p.col(m) = rm / problem.degree[m];
    *sum += rm.cwiseProduct(rm) / problem.degree[m];
  });
  double residual = r.norm();
  int iteration = 0;
  for (; iteration < options.max_iterations &&
         residual > options.tolerance * rhs_norm;
       ++iteration) {
    const Vector24 pap = ReduceNodes(n, [&](int m, Vector24* sum) {
      Map24 apm(ap.col(m).data());
      apm = problem.degree[m] * p.col(m);
      for (int e = problem.neighbour_start[m];
           e < problem.neighbour_start[m + 1];
           ++e) {
        apm -= p.col(problem.neighbours[e]);
      }
      *sum += apm.cwiseProduct(Map24(p.col(m).data()));
    });
    // Converged bones (rz = 0) stay where they are.
    const Vector24 alpha =
        (pap.array() > 0.0).select(rz.array() / pap.array(), 0.0);
    const Vector24 rz_next = ReduceNodes(n, [&](int m, Vector24* sum) {
      Map24 rm(r.col(m).data());
      x->col(m) += alpha.cwiseProduct(Map24(p.col(m).data()));
      rm -= alpha.cwiseProduct(Map24(ap.col(m).data()));
      *sum += rm.cwiseProduct(rm) / problem.degree[m];
    });
    const Vector24 beta =
        (rz.array() > 0.0).select(rz_next.array() / rz.array(), 0.0);
    const Vector24 rr = ReduceNodes(n, [&](int m, Vector24* sum) {
      Map24 rm(r.col(m).data());
      Map24 pm(p.col(m).data());
      pm = rm / problem.degree[m] + beta.cwiseProduct(pm);
      *sum += rm.cwiseProduct(rm);
    });
    rz = rz_next;
    residual = std::sqrt(rr.sum());
  }
  *relative_residual = rhs_norm > 0.0 ? residual / rhs_norm : 0.0;
  return iteration;
}

}  // namespace

SkinningWeightGrid DiffuseSkinningWeights(
    const TriangleMesh& canonical_body,
    const Eigen::MatrixXd& vertex_weights,
    const DiffusedSkinningOptions& options,
    DiffusedSkinningStats* stats) {
  const auto start = std::chrono::steady_clock::now();
  PINA_INPUT_CHECK(canonical_body.num_faces() > 0,
                   "diffused skinning: the body mesh has no faces");
  PINA_INPUT_CHECK(vertex_weights.rows() == canonical_body.num_vertices() &&
                       vertex_weights.cols() == kNumJoints,
                   "diffused skinning: expected ",
                   canonical_body.num_vertices(),
                   " x ",
                   kNumJoints,
                   " vertex weights, got ",
                   vertex_weights.rows(),
                   " x ",
                   vertex_weights.cols());
  PINA_INPUT_CHECK(options.margin >= 0.0 && options.decay_length >= 0.0 &&
                       options.cell_size > 0.0 && options.num_levels >= 1 &&
                       options.num_levels <= 8 && options.tolerance > 0.0 &&
                       options.max_iterations > 0,
                   "diffused skinning: margin >= 0, decay length >= 0, cell "
                   "size > 0, 1 to 8 levels, tolerance > 0 and iterations > 0 "
                   "expected");
  PINA_INPUT_CHECK(options.parent_blend >= 0.0 && options.parent_blend <= 1.0 &&
                       options.parent_blend_start >= 0.0 &&
                       options.parent_blend_start < options.parent_blend_end,
                   "diffused skinning: parent blend in [0, 1] and 0 <= blend "
                   "start < blend end expected");
  for (int bone = 0; bone < kNumJoints; ++bone) {
    const int parent = options.parents[bone];
    PINA_INPUT_CHECK(bone == 0 ? parent == -1 : parent >= 0 && parent < bone,
                     "diffused skinning: parent of bone ",
                     bone,
                     " is ",
                     parent,
                     " but a tree with parents[0] = -1 and parents[i] < i "
                     "expected");
  }

  // The finest lattice: whole coarsest cells over the grown box.
  Eigen::Vector3d box_min, box_max;
  canonical_body.BoundingBox(&box_min, &box_max);
  box_min.array() -= options.margin;
  box_max.array() += options.margin;
  const int coarsening = 1 << (options.num_levels - 1);
  const double coarsest_cell = options.cell_size * coarsening;
  const Eigen::Vector3i coarsest_cells = ((box_max - box_min) / coarsest_cell)
                                             .array()
                                             .ceil()
                                             .cast<int>()
                                             .max(1)
                                             .matrix();
  const Eigen::Vector3d center = 0.5 * (box_min + box_max);
  const Eigen::Vector3d half =
      0.5 * coarsest_cell * coarsest_cells.cast<double>();
  const Eigen::AlignedBox3d box(center - half, center + half);

  const MeshDistanceField distance(canonical_body);
  DiffusedSkinningStats local_stats;
  Eigen::MatrixXd node_weights;  // The previous (coarser) level's solution.
  Eigen::Vector3i previous_dims;
  for (int level = 0; level < options.num_levels; ++level) {
    const Eigen::Vector3i dims = (coarsest_cells * (1 << level)).array() + 1;
    const LaplaceProblem problem = MakeProblem(GridLattice::FromBox(box, dims),
                                               options.decay_length,
                                               canonical_body,
                                               vertex_weights,
                                               distance);
    // Start: the coarser solution, or the closest points' weights.
    Eigen::MatrixXd x(kNumJoints, problem.num_free());
    Eigen::Matrix3Xd free_positions(3, problem.num_free());
    for (int m = 0; m < problem.num_free(); ++m) {
      free_positions.col(m) =
          problem.lattice.NodePosition(problem.free_nodes[m]);
    }
    if (level == 0) {
      ParallelFor(0, problem.num_free(), [&](int64_t m) {
        x.col(m) = ClosestPointWeights(
            canonical_body, vertex_weights, distance, free_positions.col(m));
      });
    } else {
      SkinningWeightGrid coarse(box, previous_dims);
      coarse.mutable_node_weights() = node_weights;
      x = coarse.Weights(free_positions);
    }
    double relative_residual = 0.0;
    local_stats.iterations.push_back(
        SolveConjugateGradients(problem, options, &x, &relative_residual));
    local_stats.relative_residual = relative_residual;
    local_stats.num_fixed_nodes =
        static_cast<int>(problem.lattice.num_nodes()) - problem.num_free();
    node_weights = problem.values;
    for (int m = 0; m < problem.num_free(); ++m) {
      node_weights.col(problem.free_nodes[m]) = x.col(m);
    }
    previous_dims = dims;
  }
  // Unscreened, the exact solution is in [0, 1] and sums to 1, and this only
  // removes the solver's rounding; screened, the bones' weights decay
  // together away from the body and this is the normalisation.
  node_weights = node_weights.cwiseMax(0.0);
  for (Eigen::Index n = 0; n < node_weights.cols(); ++n) {
    const double sum = node_weights.col(n).sum();
    CHECK_GT(sum, 0.0);
    node_weights.col(n) /= sum;
  }
  if (options.parent_blend > 0.0) {
    const GridLattice lattice = GridLattice::FromBox(box, previous_dims);
    ParallelFor(0, node_weights.cols(), [&](int64_t n) {
      const double d = distance.SignedDistance(lattice.NodePosition(n));
      const double blend =
          options.parent_blend *
          SmoothStep(options.parent_blend_start, options.parent_blend_end, d);
      if (blend <= 0.0) return;
      const Eigen::VectorXd own = node_weights.col(n);
      Eigen::VectorXd moved = (1.0 - blend) * own;
      for (int bone = 0; bone < kNumJoints; ++bone) {
        const int parent = bone == 0 ? 0 : options.parents[bone];
        moved[parent] += blend * own[bone];
      }
      node_weights.col(n) = moved;
    });
  }
  SkinningWeightGrid grid(box, previous_dims);
  grid.mutable_node_weights() = std::move(node_weights);
  local_stats.dims = previous_dims;
  local_stats.seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start)
          .count();
  if (stats != nullptr) *stats = local_stats;
  return grid;
}

SkinningWeightGrid DiffuseBodySkinningWeights(
    const BodyPoser& poser,
    const CanonicalSkeleton& skeleton,
    const DiffusedSkinningOptions& options,
    DiffusedSkinningStats* stats) {
  DiffusedSkinningOptions model_options = options;
  model_options.parents = poser.model().parents;
  return DiffuseSkinningWeights(
      poser.PosedMesh(skeleton.canonical_pose(), Eigen::Vector3d::Zero()),
      poser.model().skinning_weights,
      model_options,
      stats);
}

}  // namespace pina
