#include "pina_ceres/eval/winding_number.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <limits>

#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr double kInverseFourPi = 1.0 / (4.0 * kPi);
constexpr int kLeafSize = 8;
// Queries per parallel work item: amortises the loop overhead while keeping
// the static schedule balanced.
constexpr int kQueryBlock = 64;

}  // namespace

FastWindingNumber::FastWindingNumber(const TriangleMesh& mesh, double beta)
    : beta_(beta) {
  CHECK_GT(beta, 0.0);
  const int num_faces = mesh.num_faces();
  std::vector<Eigen::Vector3d> centroids(num_faces);
  std::vector<double> areas(num_faces);
  std::vector<Eigen::Vector3d> area_normals(num_faces);
  for (int f = 0; f < num_faces; ++f) {
    const Eigen::Vector3i& face = mesh.faces[f];
    for (int k = 0; k < 3; ++k) {
      CHECK(face[k] >= 0 && face[k] < mesh.num_vertices())
          << "face " << f << " has vertex index " << face[k];
    }
    const Eigen::Vector3d& a = mesh.vertices[face[0]];
    const Eigen::Vector3d& b = mesh.vertices[face[1]];
    const Eigen::Vector3d& c = mesh.vertices[face[2]];
    centroids[f] = (a + b + c) / 3.0;
    area_normals[f] = 0.5 * (b - a).cross(c - a);
    areas[f] = area_normals[f].norm();
  }
  leaf_corners_.reserve(3 * static_cast<size_t>(num_faces));
  if (num_faces == 0) return;
  nodes_.reserve(2 * static_cast<size_t>(num_faces / kLeafSize + 1));
  std::vector<int> face_order(num_faces);
  for (int f = 0; f < num_faces; ++f) face_order[f] = f;
  Build(centroids, areas, area_normals, mesh, 0, num_faces, &face_order);
}

int FastWindingNumber::Build(const std::vector<Eigen::Vector3d>& centroids,
                             const std::vector<double>& areas,
                             const std::vector<Eigen::Vector3d>& area_normals,
                             const TriangleMesh& mesh,
                             int begin,
                             int end,
                             std::vector<int>* order) {
  const int index = static_cast<int>(nodes_.size());
  nodes_.emplace_back();
  // The expansion centre: the area-weighted centroid (the plain centroid mean
  // when every triangle is degenerate).
  double total_area = 0;
  Eigen::Vector3d weighted = Eigen::Vector3d::Zero();
  Eigen::Vector3d mean = Eigen::Vector3d::Zero();
  Eigen::Vector3d dipole = Eigen::Vector3d::Zero();
  Eigen::Vector3d lo =
      Eigen::Vector3d::Constant(std::numeric_limits<double>::infinity());
  Eigen::Vector3d hi = -lo;
  for (int i = begin; i < end; ++i) {
    const int f = (*order)[i];
    total_area += areas[f];
    weighted += areas[f] * centroids[f];
    mean += centroids[f];
    dipole += area_normals[f];
    lo = lo.cwiseMin(centroids[f]);
    hi = hi.cwiseMax(centroids[f]);
  }
  const Eigen::Vector3d center = total_area > 0
                                     ? Eigen::Vector3d(weighted / total_area)
                                     : Eigen::Vector3d(mean / (end - begin));
  double radius_squared = 0;
  for (int i = begin; i < end; ++i) {
    const Eigen::Vector3i& face = mesh.faces[(*order)[i]];
    for (int k = 0; k < 3; ++k) {
      radius_squared = std::max(
          radius_squared, (mesh.vertices[face[k]] - center).squaredNorm());
    }
  }
  {
    Node& node = nodes_[index];
    node.center = center;
    node.dipole = dipole;
    node.far_radius_squared = beta_ * beta_ * radius_squared;
  }
  if (end - begin <= kLeafSize) {
    Node& node = nodes_[index];
    node.first = static_cast<int>(leaf_corners_.size() / 3);
    node.count = end - begin;
    for (int i = begin; i < end; ++i) {
      const Eigen::Vector3i& face = mesh.faces[(*order)[i]];
      for (int k = 0; k < 3; ++k) {
        leaf_corners_.push_back(mesh.vertices[face[k]]);
      }
    }
    return index;
  }
  int axis = 0;
  (hi - lo).maxCoeff(&axis);
  const int middle = begin + (end - begin) / 2;
  std::nth_element(
      order->begin() + begin,
      order->begin() + middle,
      order->begin() + end,
      [&](int x, int y) { return centroids[x][axis] < centroids[y][axis]; });
  Build(centroids, areas, area_normals, mesh, begin, middle, order);
  const int right =
      Build(centroids, areas, area_normals, mesh, middle, end, order);
  nodes_[index].right = right;
  return index;
}

double FastWindingNumber::WindingNumber(const Eigen::Vector3d& query) const {
  if (nodes_.empty()) return 0.0;
  double solid_angle = 0;  // Exact part.
  double far_field = 0;    // Dipole part, times 4 pi.
  // The tree depth is about log2(F / 8) + 1; 64 levels is far beyond any mesh.
  int stack[64];
  int size = 0;
  stack[size++] = 0;
  while (size > 0) {
    const Node& node = nodes_[stack[--size]];
    const Eigen::Vector3d to_center = node.center - query;
    const double distance_squared = to_center.squaredNorm();
    if (distance_squared > node.far_radius_squared) {
      far_field += node.dipole.dot(to_center) /
                   (distance_squared * std::sqrt(distance_squared));
      continue;
    }
    if (node.count > 0) {
      const Eigen::Vector3d* corners = &leaf_corners_[3 * node.first];
      for (int t = 0; t < node.count; ++t) {
        solid_angle += TriangleSolidAngle(
            query, corners[3 * t], corners[3 * t + 1], corners[3 * t + 2]);
      }
      continue;
    }
    CHECK_LE(size + 2, 64);
    stack[size++] = node.right;
    stack[size++] = static_cast<int>(&node - nodes_.data()) + 1;
  }
  return (solid_angle + far_field) * kInverseFourPi;
}

double FastWindingNumber::ExactWindingNumber(
    const Eigen::Vector3d& query) const {
  double solid_angle = 0;
  for (size_t i = 0; i + 2 < leaf_corners_.size(); i += 3) {
    solid_angle += TriangleSolidAngle(
        query, leaf_corners_[i], leaf_corners_[i + 1], leaf_corners_[i + 2]);
  }
  return solid_angle * kInverseFourPi;
}

std::vector<double> FastWindingNumber::WindingNumbers(
    const std::vector<Eigen::Vector3d>& queries) const {
  const int64_t count = static_cast<int64_t>(queries.size());
  std::vector<double> winding(queries.size());
  ParallelFor(0, (count + kQueryBlock - 1) / kQueryBlock, [&](int64_t block) {
    const int64_t end = std::min(count, (block + 1) * kQueryBlock);
    for (int64_t i = block * kQueryBlock; i < end; ++i) {
      winding[i] = WindingNumber(queries[i]);
    }
  });
  return winding;
}

std::vector<uint8_t> FastWindingNumber::InsideFlags(
    const std::vector<Eigen::Vector3d>& queries) const {
  const std::vector<double> winding = WindingNumbers(queries);
  std::vector<uint8_t> inside(winding.size());
  for (size_t i = 0; i < winding.size(); ++i) inside[i] = winding[i] > 0.5;
  return inside;
}

}  // namespace pina
