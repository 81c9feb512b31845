// What a depth camera sees of a posed body, and how a frame's observation
// accounts for it — the basis of pose initialisation's clothing-robust
// validity, its free-space term and its hidden-joint hold (init/body_fitter.h).
//
// A body vertex is visible when it faces the camera, projects into the image
// and is not behind the body's own rendered depth. Against the observation
// (a coarse depth map of the observed points) each visible vertex is
//   * explained: an observed point at its depth (within a tolerance);
//   * hidden: the observed surface lies in front of it (loose clothing, hair,
//     another person's arm, an object): the observation says nothing against
//     it, and the joint it belongs to is not seen;
//   * in front: it sticks out in front of the observed surface along its
//     camera ray, or projects outside the person mask: the body is where the
//     observation says there is empty space (a wrong pose or placement);
//   * unknown: inside the mask but no observed point nearby (sparse samples).
// Clothing far from the body (a wide skirt, a long coat) makes the legs
// hidden, not wrong: a body is valid when it lies inside the observation
// (few vertices in front) and explains a part of it (enough explained).
#ifndef PINA_CERES_INIT_BODY_VISIBILITY_H_
#define PINA_CERES_INIT_BODY_VISIBILITY_H_

#include <Eigen/Core>
#include <Eigen/Geometry>
#include <vector>

#include "pina_ceres/geometry/camera.h"
#include "pina_ceres/geometry/triangle_mesh.h"
#include "pina_ceres/init/frame_observation.h"

namespace pina {

// The visible vertices of `mesh` (which must have vertex normals), decided by
// a depth render of `render_width` pixels across (scaled from `camera`) with
// `occlusion_tolerance` metres of slack behind the rendered depth.
struct VisibleVertices {
  std::vector<int> vertices;
  double mean_depth = 0;  // Camera z of the visible vertices (0 if none).
};
VisibleVertices FindVisibleVertices(const TriangleMesh& mesh,
                                    const CameraIntrinsics& camera,
                                    const Eigen::Isometry3d& cam_from_world,
                                    int render_width,
                                    double occlusion_tolerance);

// The observed points as a depth map of square cells: per cell the smallest
// camera depth. The cell size follows the sampling density (about two
// points' spacing in the mask), so sparse samples still cover the person.
class ObservedDepthMap {
 public:
  ObservedDepthMap(const FrameObservation& frame,
                   const CameraIntrinsics& camera,
                   const Eigen::Isometry3d& cam_from_world);

  // Smallest observed depth in the cell of `pixel` (`nearest`) and in it and
  // its 8 neighbours (`nearest_around`); 0 where no observed point is.
  struct Depths {
    double nearest = 0;
    double nearest_around = 0;
  };
  Depths DepthAt(const Eigen::Vector2d& pixel) const;
  double cell_pixels() const { return cell_; }

 private:
  double cell_ = 4;
  int columns_ = 0;
  int rows_ = 0;
  std::vector<float> depth_;  // 0 = empty cell.
};

enum class VertexEvidence { kExplained, kHidden, kInFront, kUnknown };

struct EvidenceOptions {
  double depth_tolerance = 0.03;  // Metres along the ray (noise, thin layer).
  double mask_tolerance = 2.0;    // Pixels outside the mask still accepted.
  // Vertices seen at a grazing angle (the cosine between their normal and
  // the ray to the camera below this) lie on the silhouette, where one pixel
  // of mask or a mixed depth decides their label: they are kUnknown. (With
  // the subject's true body and pose, 8 % of the visible vertices of a
  // Kinect-noise frame were otherwise in front.)
  double min_facing_cosine = 0.25;
};

// Per visible vertex of `mesh` (in `visible` order) its evidence in `frame`;
// `in_front_depth` (may be null) receives the observed depth the in-front
// vertices should move back to (0 for a vertex outside the mask).
std::vector<VertexEvidence> ClassifyVisibleVertices(
    const TriangleMesh& mesh,
    const std::vector<int>& visible,
    const FrameObservation& frame,
    const ObservedDepthMap& observed,
    const CameraIntrinsics& camera,
    const Eigen::Isometry3d& cam_from_world,
    const EvidenceOptions& options,
    std::vector<double>* in_front_depth = nullptr);

// The visible vertices of `mesh` (with vertex normals) in a depth frame and
// their evidence: FindVisibleVertices, then ClassifyVisibleVertices against
// the frame's ObservedDepthMap.
struct MeshEvidence {
  VisibleVertices visible;
  std::vector<VertexEvidence> evidence;  // Per visible vertex.
  std::vector<double> in_front_depth;    // Per visible vertex, as above.
};
MeshEvidence FindMeshEvidence(const TriangleMesh& mesh,
                              const FrameObservation& frame,
                              const CameraIntrinsics& camera,
                              const Eigen::Isometry3d& cam_from_world,
                              int render_width,
                              double occlusion_tolerance,
                              const EvidenceOptions& options);

// Counts of a frame's evidence, and the validity rule.
struct BodyEvidence {
  int visible = 0;
  int explained = 0;
  int hidden = 0;
  int in_front = 0;
  int unknown = 0;
  double explained_fraction() const {
    return visible > 0 ? static_cast<double>(explained) / visible : 0.0;
  }
  double in_front_fraction() const {
    return visible > 0 ? static_cast<double>(in_front) / visible : 1.0;
  }
};
BodyEvidence CountEvidence(const std::vector<VertexEvidence>& evidence);

}  // namespace pina

#endif  // PINA_CERES_INIT_BODY_VISIBILITY_H_
