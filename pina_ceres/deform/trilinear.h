// GridLattice: the node lattice of a regular voxel grid and trilinear
// interpolation stencils on it (corner nodes, weights and their spatial
// derivatives), shared by the skinning-weight grid and the per-pose grid of
// blended bone transforms.
#ifndef PINA_CERES_DEFORM_TRILINEAR_H_
#define PINA_CERES_DEFORM_TRILINEAR_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <algorithm>
#include <cstdint>

namespace pina {

// Nodes at origin + (i, j, k) * spacing, 0 <= i < dims.x() etc.; node
// (i, j, k) has the linear index i + dims.x() * (j + dims.y() * k). Points
// outside the box are clamped to it, so the interpolant is constant along the
// clamped axes (derivative zero there).
struct GridLattice {
  Eigen::Vector3d origin = Eigen::Vector3d::Zero();
  Eigen::Vector3d spacing = Eigen::Vector3d::Ones();
  Eigen::Vector3i dims = Eigen::Vector3i::Constant(2);
  // 1 / spacing, kept with it (Stencil is the hot loop of the grid search).
  Eigen::Vector3d inverse_spacing = Eigen::Vector3d::Ones();

  // `dims` >= 2 per axis and a non-empty box (CHECKed by the users).
  static GridLattice FromBox(const Eigen::AlignedBox3d& box,
                             const Eigen::Vector3i& dims) {
    GridLattice lattice;
    lattice.origin = box.min();
    lattice.dims = dims;
    lattice.spacing =
        box.sizes().cwiseQuotient((dims.array() - 1).cast<double>().matrix());
    lattice.inverse_spacing = lattice.spacing.cwiseInverse();
    return lattice;
  }

  int64_t num_nodes() const {
    return static_cast<int64_t>(dims.x()) * dims.y() * dims.z();
  }
  Eigen::AlignedBox3d box() const {
    return Eigen::AlignedBox3d(
        origin,
        origin +
            spacing.cwiseProduct((dims.array() - 1).cast<double>().matrix()));
  }
  Eigen::Vector3d NodePosition(int64_t index) const {
    const int64_t i = index % dims.x();
    const int64_t j = (index / dims.x()) % dims.y();
    const int64_t k = index / (static_cast<int64_t>(dims.x()) * dims.y());
    return origin +
           spacing.cwiseProduct(Eigen::Vector3d(static_cast<double>(i),
                                                static_cast<double>(j),
                                                static_cast<double>(k)));
  }

  // Corner c = bx + 2 by + 4 bz of the cell containing p: node index
  // corners[c], interpolation weight weights[c] and, when `derivatives` is not
  // null, d weights[c] / d p_a in derivatives[a][c].
  inline void Stencil(const double* p,
                      int64_t* corners,
                      double* weights,
                      double (*derivatives)[8]) const {
    int cell[3];
    double t[3];
    double dt[3];  // d t / d p: 1 / spacing inside the box, 0 when clamped.
    for (int a = 0; a < 3; ++a) {
      double u = (p[a] - origin[a]) * inverse_spacing[a];
      dt[a] = inverse_spacing[a];
      const double last = static_cast<double>(dims[a] - 1);
      // Written so that NaN falls into the clamp (and is caught upstream).
      if (!(u > 0.0)) {
        u = 0.0;
        dt[a] = 0.0;
      } else if (u > last) {
        u = last;
        dt[a] = 0.0;
      }
      cell[a] = std::min(static_cast<int>(u), dims[a] - 2);
      t[a] = u - cell[a];
    }
    const int64_t stride_y = dims.x();
    const int64_t stride_z = static_cast<int64_t>(dims.x()) * dims.y();
    const int64_t base = cell[0] + stride_y * cell[1] + stride_z * cell[2];
    const double wx[2] = {1.0 - t[0], t[0]};
    const double wy[2] = {1.0 - t[1], t[1]};
    const double wz[2] = {1.0 - t[2], t[2]};
    const double sign[2] = {-1.0, 1.0};
    for (int c = 0; c < 8; ++c) {
      const int bx = c & 1, by = (c >> 1) & 1, bz = (c >> 2) & 1;
      corners[c] = base + bx + stride_y * by + stride_z * bz;
      weights[c] = wx[bx] * wy[by] * wz[bz];
      if (derivatives != nullptr) {
        derivatives[0][c] = sign[bx] * dt[0] * wy[by] * wz[bz];
        derivatives[1][c] = wx[bx] * sign[by] * dt[1] * wz[bz];
        derivatives[2][c] = wx[bx] * wy[by] * sign[bz] * dt[2];
      }
    }
  }
};

}  // namespace pina

#endif  // PINA_CERES_DEFORM_TRILINEAR_H_
