// The reconstruction metrics of PINA (volumetric IoU, Chamfer-L2 in cm and
// normal consistency) between a predicted and a ground-truth mesh, with the
// sample counts, seeds and definitions fixed here so that every number in the
// benchmark tables means the same thing.
//
// Definitions (meshes in metres; MeshMetricsOptions holds the defaults):
//  - Volumetric IoU = |inside both| / |inside either| over N = num_samples
//    points: round(N * (1 - near_surface_fraction)) uniform in the joint
//    bounding box of both meshes padded on every side by box_padding times
//    its largest side, and the rest near the ground-truth surface
//    (area-weighted surface samples plus isotropic Gaussian offsets of
//    standard deviation near_surface_sigma). A point is inside a mesh when its
//    generalized winding number exceeds 0.5 (eval/winding_number.h), which
//    stays meaningful for meshes with small holes. Because half of the points
//    lie near the surface this is a surface-weighted IoU (common practice in
//    implicit-surface evaluation; PINA does not state its sampling), much
//    stricter than the plain volume ratio (the default body with its root
//    turned 10 degrees and moved 3 cm scores about 0.34).
//    near_surface_fraction = 0 gives the plain volume ratio, and
//    MeshMetrics::volume_iou reports it from the uniform points alone.
//  - Chamfer-L2 (cm) = (mean_{x in S_pred} d(x, M_gt) +
//    mean_{y in S_gt} d(y, M_pred)) / 2 * cm_per_unit, where S_* are
//    num_samples area-weighted surface samples of each mesh and d is the
//    Euclidean (not squared) distance to the closest point of the other
//    surface (point-to-triangle, exact).
//  - Normal consistency = the average over both directions of
//    mean |n(x) . n_other(closest point of x)|, with n(x) the unit normal of
//    the sample's face and n_other that of the triangle holding the closest
//    point (for a closest point on an edge or a vertex, one of the triangles
//    sharing it, chosen deterministically). 1 is perfect; the absolute value
//    ignores orientation flips.
//  - Seeds: every random stream is derived from `seed` (see the .cc file), so
//    a (pred, gt, options) triple always gives the same numbers.
// Triangles of zero area are ignored (they bound no volume and have no
// normal).
#ifndef PINA_CERES_EVAL_MESH_METRICS_H_
#define PINA_CERES_EVAL_MESH_METRICS_H_

#include <Eigen/Core>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

struct MeshMetricsOptions {
  // IoU points, and surface samples per mesh for Chamfer and NC.
  int num_samples = 100000;
  uint64_t seed = 1;
  // Share of the IoU points drawn near the ground-truth surface.
  double near_surface_fraction = 0.5;
  // Standard deviation of their offsets, mesh units (1 cm for metres).
  double near_surface_sigma = 0.01;
  // Padding of the joint bounding box on every side, as a fraction of its
  // largest side.
  double box_padding = 0.1;
  // Accuracy parameter of the fast winding number (Barill et al. 2018).
  double winding_beta = 2.0;
  // Chamfer distances are reported in centimetres of metre-unit meshes.
  double cm_per_unit = 100.0;
};

struct MeshMetrics {
  double iou = 0;
  // The IoU over the uniform points only: an estimate of the plain volume
  // ratio |A and B| / |A or B| (NaN without uniform points).
  double volume_iou = 0;
  double chamfer_l2_cm = 0;
  double normal_consistency = 0;
  // The directed halves (averaged into the two above).
  double chamfer_pred_to_gt_cm = 0;
  double chamfer_gt_to_pred_cm = 0;
  double normal_consistency_pred_to_gt = 0;
  double normal_consistency_gt_to_pred = 0;
};

// Throws InputError "<name>: ..." unless the mesh has at least one triangle of
// positive area, finite vertices and face indices in range.
void CheckEvaluableMesh(const TriangleMesh& mesh, const std::string& name);

// All three metrics (CheckEvaluableMesh is applied to both meshes, named
// "predicted mesh" and "ground-truth mesh"). Runs on NumThreads() threads.
MeshMetrics EvaluateMeshes(const TriangleMesh& pred,
                           const TriangleMesh& gt,
                           const MeshMetricsOptions& options = {});

// A ground-truth mesh prepared once for scoring many predictions against it
// (pina_bench scores every method's mesh of a frame against the same truth):
// the mesh without its zero-area triangles, its winding-number tree and
// distance field, its face normals, its surface samples and the near-surface
// IoU points, all drawn from the options' seed. EvaluateMeshes(pred, gt,
// options) is EvaluateMeshes(pred, PreparedMesh(gt, options)), so both give
// the same numbers. Immutable, so one PreparedMesh may serve several threads.
class PreparedMesh {
 public:
  // Checks the options and the mesh (CheckEvaluableMesh, errors starting with
  // `name`).
  PreparedMesh(const TriangleMesh& gt,
               const MeshMetricsOptions& options,
               const std::string& name = "ground-truth mesh");
  ~PreparedMesh();
  PreparedMesh(PreparedMesh&&) noexcept;
  PreparedMesh& operator=(PreparedMesh&&) noexcept;

  const MeshMetricsOptions& options() const { return options_; }

 private:
  friend MeshMetrics EvaluateMeshes(const TriangleMesh& pred,
                                    const PreparedMesh& gt);
  struct Parts;  // Defined in the .cc file.

  MeshMetricsOptions options_;
  std::unique_ptr<const Parts> parts_;
};

// The metrics of `pred` against a prepared ground truth, with its options.
MeshMetrics EvaluateMeshes(const TriangleMesh& pred, const PreparedMesh& gt);

// The parts, with the same definitions.
double VolumetricIoU(const TriangleMesh& pred,
                     const TriangleMesh& gt,
                     const MeshMetricsOptions& options = {});
// The IoU sample points, uniform and near-surface points interleaved (so that
// parallel loops over them are balanced); uniform[i] is 1 for a box point.
struct IoUSamples {
  std::vector<Eigen::Vector3d> points;
  std::vector<uint8_t> uniform;
};
IoUSamples IoUSamplePoints(const TriangleMesh& pred,
                           const TriangleMesh& gt,
                           const MeshMetricsOptions& options);
// |inside both| / |inside either| of two inside flags per point, counting
// only the points with (*selected)[i] != 0 when `selected` is given (1 when
// no counted point is inside either: two empty shapes agree).
double IoUOfInsideFlags(const std::vector<uint8_t>& inside_a,
                        const std::vector<uint8_t>& inside_b,
                        const std::vector<uint8_t>* selected = nullptr);

}  // namespace pina

#endif  // PINA_CERES_EVAL_MESH_METRICS_H_
