// ClothedSubject: a body (the default body or a user's model, with shape
// coefficients) wearing clothing the naked body cannot explain, as ground
// truth for synthetic sequences.
//
// Construction, in the canonical space of the avatar (the shaped body in the
// Da-pose, deform/canonical_skeleton.h): the clothed subject is the implicit
// surface
//   min(body SDF - layer_thickness, skirt, dress, jacket hem, collar, hood,
//       hair)
// where every garment is an approximate signed distance (skirt, dress and
// jacket hem: open truncated elliptical cone shells attached above the hips;
// collar: a torus around the neck; hood: a flattened ellipsoid lying on the
// upper back; hair: a bumpy ellipsoid around the head), extracted as ONE closed
// mesh with marching tetrahedra (geometry/iso_surface.h). Posing: clothing near
// the body (the layer, hair, collar, hood, the top of a skirt) is attached to
// its nearest body point: it keeps its offset in the frame of that body
// triangle as the posed body moves, so the body stays inside it however the
// body's skinning deforms. The parts of a skirt, dress or jacket hem away from
// the body use linear blend skinning instead (weights of the nearest canonical
// body point blended towards the pelvis, so that the garment does not tear
// between the legs, smoothed over the mesh); the two blend smoothly in between.
// On top come pose-dependent displacements, so that explaining it needs a
// pose-conditioned shape:
//   - hem swing: skirt, dress and jacket-hem vertices away from the body are
//     rotated about the waist's left-right axis by s * flexion, where flexion
//     is the forward angle of the nearer thigh (blended smoothly across the
//     front) and s grows from 0 at the top of the shell to 1 at the hem;
//   - wrinkles: near elbows and knees, an outward normal displacement
//     A * (bend / 90 deg) * (1 + sin(2 pi u / wavelength + phase)) / 2, with u
//     the position along the bone and bend the joint's rotation angle.
#ifndef PINA_CERES_SYNTH_CLOTHED_SUBJECT_H_
#define PINA_CERES_SYNTH_CLOTHED_SUBJECT_H_

#include <Eigen/Core>
#include <cstdint>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

enum class GarmentType {
  kNone,        // The naked body (no clothing mesh: the body's own mesh).
  kTight,       // A thin uniform layer.
  kSkirt,       // Layer + flared skirt + hair volume.
  kJacketHood,  // Thicker layer + wide jacket hem + collar and hood + hair.
  kDress,       // Layer + a wide dress flaring from the waist to below the
                // knees, clear of the legs + long hair.
};

struct ClothedSubjectOptions {
  // The preset these options started from (set by ClothedSubjectPreset;
  // written to seq.flags' comment). The defaults are "skirt"'s.
  std::string preset = "skirt";
  GarmentType garment = GarmentType::kSkirt;
  // Scales the garments' distance from the body (skirt, dress and hem flare,
  // hood and collar size, wrinkle amplitude); 1 is the preset's design.
  double looseness = 1.0;
  // Uniform clothing layer over the whole body (metres).
  double layer_thickness = 0.006;
  bool hair = true;
  // Hem waviness, hair bumps and wrinkle phases.
  uint64_t seed = 1;
  // Lattice spacing of the extraction; 1.5 cm gives 37k ("tight") to 63k
  // ("skirt") vertices, about 1.5 to 3 MB of binary PLY per mesh. The
  // skirt and hem shells are at least 1.6 spacings thick (thinner shells
  // would be extracted with holes).
  double voxel_size = 0.015;
  // Taubin iterations after extraction. Off by default: smoothing folds the
  // thin fillets where garments meet the body (body points then poke out).
  int smoothing_iterations = 0;
  // Pose-dependent deformation (0 turns it off).
  double hem_swing = 1.0;             // Fraction of the thigh swing.
  double wrinkle_amplitude = 0.008;   // Metres at 90 degrees of bend.
  double wrinkle_wavelength = 0.045;  // Metres along the bone.
};

// Presets: "naked", "tight", "skirt", "jacket_hood", "dress"
// (ClothedSubjectNames()). Throws InputError for another name.
//   dress: an 8 mm layer and a wide, long dress: a cone shell from 3 cm above
//   spine1 (the waist) to 35 % of the way from the knees to the ankles
//   (mid-calf), whose hem radii are grown until the inner rim of the wavy hem
//   is at least 8 + 5 * looseness cm (13 cm at the default looseness) from
//   the canonical (Da-pose) body all around, measured against the body mesh;
//   long hair as for the skirt. Posing as for the skirt (pelvis-blended
//   skinning away from the legs), the hem swinging with 60 % of the nearer
//   thigh's flexion: walking legs stay inside the dress, but in a deep squat
//   the thighs pass through it (the swing is a rotation, the dress does not
//   drape over them).
ClothedSubjectOptions ClothedSubjectPreset(const std::string& name);
const std::vector<std::string>& ClothedSubjectNames();

// The garment geometry the subject was built with (canonical space), for
// tests and reports.
struct GarmentGeometry {
  bool has_hem = false;  // Skirt, dress or jacket hem.
  double hem_top_y = 0;  // Where the shell starts (inside the body).
  double hem_y = 0;      // Lower edge of the shell.
  Eigen::Vector2d hem_center = Eigen::Vector2d::Zero();  // (x, z).
  Eigen::Vector2d hem_radii = Eigen::Vector2d::Zero();   // (x, z) at the hem.
};

class MeshDistanceField;

class ClothedSubject {
 public:
  // Keeps a reference to `body`, which must outlive the subject.
  ClothedSubject(const BodyModel& body,
                 const Eigen::VectorXd& betas,
                 const ClothedSubjectOptions& options);

  const ClothedSubjectOptions& options() const { return options_; }
  const BodyPoser& poser() const { return poser_; }
  const CanonicalSkeleton& skeleton() const { return skeleton_; }
  // The shaped body in the canonical pose.
  const TriangleMesh& canonical_body() const { return canonical_body_; }
  // The clothed subject in the canonical pose (closed, outward oriented).
  const TriangleMesh& canonical_mesh() const { return canonical_mesh_; }
  const GarmentGeometry& garment_geometry() const { return geometry_; }
  // Skinning weights of canonical_mesh() vertices, (V, 24), rows sum to 1.
  const Eigen::MatrixXd& skinning_weights() const { return weights_; }

  // The clothed mesh posed by `pose` and `translation` (world coordinates, the
  // same convention as BodyPoser::PosedMesh). Thread safe.
  TriangleMesh PosedMesh(const PoseVector& pose,
                         const Eigen::Vector3d& translation) const;
  // Canonical vertices with the pose-dependent displacements of `pose` (before
  // skinning).
  std::vector<Eigen::Vector3d> DeformedCanonicalVertices(
      const PoseVector& pose) const;

 private:
  // Both take the canonical body's distance field (built once; null for a
  // naked subject).
  void BuildMesh(const MeshDistanceField* body_distance);
  void BuildWeightsAndDeformation(const MeshDistanceField* body_distance);

  ClothedSubjectOptions options_;
  BodyPoser poser_;
  CanonicalSkeleton skeleton_;
  TriangleMesh canonical_body_;
  TriangleMesh canonical_mesh_;
  GarmentGeometry geometry_;
  Eigen::MatrixXd weights_;
  std::vector<Eigen::Vector3d> canonical_normals_;
  // Surface attachment: each vertex's nearest canonical body face, the
  // barycentric coordinates of the nearest point on it, and its offset from
  // that point in the face's frame (see FaceFrame in the .cc file).
  std::vector<int> attached_face_;
  std::vector<Eigen::Vector3d> attached_barycentric_;
  std::vector<Eigen::Matrix3d> canonical_face_frames_;  // Per body face.
  // Per vertex: 0 = follows the body surface, 1 = linear blend skinning
  // (garment parts away from the body), smooth in between.
  std::vector<double> skinning_blend_;
  // Per vertex: hem swing factor (0 = none, 1 = the hem) and the weight of
  // the left thigh in the swing (the right one gets 1 - it).
  std::vector<double> swing_;
  std::vector<double> swing_left_;
  // Per vertex and wrinkle joint (elbows, knees): falloff weight and position
  // along the bone (metres).
  struct Wrinkle {
    int vertex;
    int joint;
    double weight;
    double along;
  };
  std::vector<Wrinkle> wrinkles_;
  std::vector<double> wrinkle_phase_;  // Per wrinkle joint.
};

// Closed-manifold check of a triangle mesh: every undirected edge is shared by
// exactly two faces that traverse it in opposite directions (consistent
// orientation), and no face is degenerate in its indices.
bool IsClosedOrientedManifold(const TriangleMesh& mesh);

}  // namespace pina

#endif  // PINA_CERES_SYNTH_CLOTHED_SUBJECT_H_
