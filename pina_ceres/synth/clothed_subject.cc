#include "pina_ceres/synth/clothed_subject.h"

#include <glog/logging.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <cmath>
#include <map>
#include <memory>
#include <random>
#include <utility>

#include "pina_ceres/geometry/iso_surface.h"
#include "pina_ceres/geometry/mesh_distance.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/math.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

using Eigen::Vector2d;
using Eigen::Vector3d;

// Lower-body bones: vertices mostly skinned to them are candidates for the
// skirt / hem blending towards the pelvis.
constexpr std::array<int, 10> kLowerBodyBones = {
    0, 1, 2, 3, 4, 5, 7, 8, 10, 11};
// Wrinkle joints (bend angle drives the amplitude) and the child joint that
// gives the bone direction.
constexpr std::array<int, 4> kWrinkleJoints = {18, 19, 4, 5};
constexpr std::array<int, 4> kWrinkleChildren = {20, 21, 7, 8};

// Polynomial smooth minimum (Quilez): min(a, b) minus a blend of up to k / 4
// where the two are within k, so unions get a fillet instead of a crease.
double SmoothMin(double a, double b, double k) {
  const double h = std::max(k - std::abs(a - b), 0.0) / k;
  return std::min(a, b) - 0.25 * h * h * k;
}

// Approximate signed distance to an axis-aligned ellipsoid (the distance along
// the ray from the centre; exact for spheres, correct sign everywhere).
double EllipsoidDistance(const Vector3d& p,
                         const Vector3d& center,
                         const Vector3d& radii) {
  const Vector3d q = p - center;
  const double rho = q.cwiseQuotient(radii).norm();
  if (rho < 1e-12) return -radii.minCoeff();
  return q.norm() * (1.0 - 1.0 / rho);
}

// Extents of the body around (center.x, center.z) in the slab |y - y0| < half.
Vector2d SlabExtents(const TriangleMesh& body,
                     double y0,
                     double half,
                     const Vector2d& center) {
  Vector2d extents = Vector2d::Zero();
  for (const Vector3d& v : body.vertices) {
    if (std::abs(v.y() - y0) > half) continue;
    extents.x() = std::max(extents.x(), std::abs(v.x() - center.x()));
    extents.y() = std::max(extents.y(), std::abs(v.z() - center.y()));
  }
  return extents;
}

// An open truncated cone shell with a super-elliptic cross-section, from
// top_y (radii top_radii) down to the hem at hem_y (radii hem_radii); the hem
// edge waves by hem_wave metres.
struct ConeShell {
  double top_y = 0, hem_y = 0;
  Vector2d center = Vector2d::Zero();
  Vector2d top_radii = Vector2d::Zero(), hem_radii = Vector2d::Zero();
  double thickness = 0.01;
  double hem_wave = 0.0;
  double wave_phase = 0.0;

  double Distance(const Vector3d& p) const {
    constexpr double kExponent = 3.0;  // Boxier than an ellipse: more
                                       // clearance on the diagonals.
    const double t = std::clamp((top_y - p.y()) / (top_y - hem_y), 0.0, 1.0);
    const Vector2d radii = top_radii + t * (hem_radii - top_radii);
    const Vector2d q(p.x() - center.x(), p.z() - center.y());
    const double norm = q.norm();
    const double rho =
        std::pow(std::pow(std::abs(q.x()) / radii.x(), kExponent) +
                     std::pow(std::abs(q.y()) / radii.y(), kExponent),
                 1.0 / kExponent);
    const double radial =
        rho > 1e-9 ? norm * (1.0 - 1.0 / rho) : -radii.minCoeff();
    const double angle = std::atan2(q.y(), q.x());
    const double hem = hem_y + hem_wave * std::sin(5.0 * angle + wave_phase);
    return std::max(
        {std::abs(radial) - 0.5 * thickness, hem - p.y(), p.y() - top_y});
  }

  // The inner edge of the hem at `angle` (about +y, from +x towards +z, as
  // in Distance): the innermost, lowest point of the shell there.
  Vector3d InnerHemPoint(double angle) const {
    constexpr double kExponent = 3.0;
    const Vector2d direction(std::cos(angle), std::sin(angle));
    const double boundary =
        1.0 /
        std::pow(
            std::pow(std::abs(direction.x()) / hem_radii.x(), kExponent) +
                std::pow(std::abs(direction.y()) / hem_radii.y(), kExponent),
            1.0 / kExponent);
    const Vector2d q = center + (boundary - 0.5 * thickness) * direction;
    return Vector3d(
        q.x(), hem_y + hem_wave * std::sin(5.0 * angle + wave_phase), q.y());
  }
};

// Grows the hem radii of `shell` until the inner edge of its hem is at least
// `clearance` from `body` all around (sampled every 2 degrees).
void GrowHemToClear(const MeshDistanceField& body,
                    double clearance,
                    ConeShell* shell) {
  constexpr int kSamples = 180;
  for (int iteration = 0; iteration < 50; ++iteration) {
    double nearest = 1e9;
    for (int k = 0; k < kSamples; ++k) {
      const double angle = 2.0 * M_PI * k / kSamples;
      nearest = std::min(
          nearest, body.ClosestPoint(shell->InnerHemPoint(angle)).distance);
    }
    if (nearest >= clearance) return;
    shell->hem_radii += Vector2d::Constant(clearance - nearest + 0.002);
  }
  LOG(FATAL) << "the hem does not clear the body";
}

Vector3d JointPosition(const CanonicalSkeleton& skeleton, int joint) {
  const Eigen::Matrix<double, 3, 4>& transform =
      skeleton.canonical_transforms()[joint];
  return transform.leftCols<3>() *
             skeleton.rest_joints().row(joint).transpose() +
         transform.col(3);
}

// Flexion of a hip (thigh forward = positive) from its local rotation: the
// angle of the thigh direction R (0, -1, 0) in the sagittal plane.
// Orthonormal frame of triangle `face` (columns: first edge, in-plane
// perpendicular, normal).
Eigen::Matrix3d FaceFrame(const TriangleMesh& mesh, int face) {
  const Eigen::Vector3i& f = mesh.faces[face];
  const Vector3d e1 = mesh.vertices[f[1]] - mesh.vertices[f[0]];
  const Vector3d e2 = mesh.vertices[f[2]] - mesh.vertices[f[0]];
  Vector3d normal = e1.cross(e2);
  Eigen::Matrix3d frame;
  if (normal.norm() < 1e-14 || e1.norm() < 1e-14)
    return Eigen::Matrix3d::Identity();
  normal.normalize();
  frame.col(0) = e1.normalized();
  frame.col(1) = normal.cross(frame.col(0));
  frame.col(2) = normal;
  return frame;
}

double HipFlexion(const PoseVector& pose, int hip) {
  const Eigen::Matrix3d rotation = AxisAngleToRotation(pose.data() + 3 * hip);
  const Vector3d thigh = rotation * Vector3d(0, -1, 0);
  return std::atan2(thigh.z(), -thigh.y());
}

}  // namespace

const std::vector<std::string>& ClothedSubjectNames() {
  static const std::vector<std::string> names = {
      "naked", "tight", "skirt", "jacket_hood", "dress"};
  return names;
}

ClothedSubjectOptions ClothedSubjectPreset(const std::string& name) {
  ClothedSubjectOptions options;
  if (name == "naked") {
    options.garment = GarmentType::kNone;
    options.hair = false;
  } else if (name == "tight") {
    options.garment = GarmentType::kTight;
    options.layer_thickness = 0.005;
    options.hair = false;
  } else if (name == "skirt") {
    options.garment = GarmentType::kSkirt;
    options.layer_thickness = 0.006;
  } else if (name == "jacket_hood") {
    options.garment = GarmentType::kJacketHood;
    options.layer_thickness = 0.012;
  } else if (name == "dress") {
    options.garment = GarmentType::kDress;
    options.layer_thickness = 0.008;
    // A long dress swings less than the thighs (with the full swing a
    // stepping thigh would push through the back of it).
    options.hem_swing = 0.6;
  } else {
    std::string names;
    for (const std::string& known : ClothedSubjectNames()) names += " " + known;
    throw InputError(
        StrCat("unknown subject '", name, "'; expected one of:", names));
  }
  options.preset = name;
  return options;
}

ClothedSubject::ClothedSubject(const BodyModel& body,
                               const Eigen::VectorXd& betas,
                               const ClothedSubjectOptions& options)
    : options_(options), poser_(body, betas), skeleton_(poser_) {
  PINA_INPUT_CHECK(options.looseness >= 0 && options.looseness <= 3,
                   "subject looseness must be in [0, 3], got ",
                   options.looseness);
  PINA_INPUT_CHECK(options.voxel_size >= 0.005 && options.voxel_size <= 0.05,
                   "subject voxel size must be in [0.005, 0.05] m, got ",
                   options.voxel_size);
  canonical_body_ =
      poser_.PosedMesh(skeleton_.canonical_pose(), Vector3d::Zero());
  std::unique_ptr<MeshDistanceField> body_distance;
  if (options_.garment != GarmentType::kNone) {
    body_distance = std::make_unique<MeshDistanceField>(canonical_body_);
  }
  BuildMesh(body_distance.get());
  BuildWeightsAndDeformation(body_distance.get());
}

void ClothedSubject::BuildMesh(const MeshDistanceField* body_distance_field) {
  if (options_.garment == GarmentType::kNone) {
    canonical_mesh_ = canonical_body_;
    canonical_mesh_.ComputeVertexNormals();
    return;
  }
  std::mt19937_64 random(options_.seed);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * M_PI);
  const double loose = options_.looseness;
  const Vector3d pelvis = JointPosition(skeleton_, kPelvis);
  const Vector3d hips = 0.5 * (JointPosition(skeleton_, kLeftHip) +
                               JointPosition(skeleton_, kRightHip));
  const Vector3d knees =
      0.5 * (JointPosition(skeleton_, 4) + JointPosition(skeleton_, 5));
  const Vector3d neck = JointPosition(skeleton_, kNeck);
  const Vector3d head = JointPosition(skeleton_, kHead);
  const Vector2d center(pelvis.x(), pelvis.z());

  const bool skirt = options_.garment == GarmentType::kSkirt;
  const bool jacket = options_.garment == GarmentType::kJacketHood;
  const bool dress = options_.garment == GarmentType::kDress;
  CHECK(body_distance_field != nullptr);
  const MeshDistanceField& body_distance = *body_distance_field;
  ConeShell shell;
  if (skirt || jacket || dress) {
    shell.center = center;
    if (skirt) {
      shell.top_y = pelvis.y() + 0.10;
      shell.hem_y = hips.y() - 0.75 * (hips.y() - knees.y());
      shell.thickness = 0.016;
    } else if (dress) {
      const Vector3d ankles = 0.5 * (JointPosition(skeleton_, kLeftAnkle) +
                                     JointPosition(skeleton_, kRightAnkle));
      shell.top_y = JointPosition(skeleton_, kSpine1).y() + 0.03;
      shell.hem_y = knees.y() - 0.35 * (knees.y() - ankles.y());
      shell.thickness = 0.016;
    } else {
      shell.top_y = JointPosition(skeleton_, kSpine1).y() + 0.03;
      shell.hem_y = hips.y() - 0.08;
      shell.thickness = 0.016;
    }
    // A shell thinner than about 1.6 lattice spacings would be extracted
    // with holes (no sample inside it).
    shell.thickness = std::max(shell.thickness, 1.6 * options_.voxel_size);
    // The dress's shell slants by up to about 30 degrees, which makes it
    // thinner across than along the horizontal.
    if (dress) {
      shell.thickness = std::max(shell.thickness, 2.0 * options_.voxel_size);
    }
    // The top sits inside the body (the union hides it); the hem clears the
    // legs by `clearance` at the hem height.
    shell.top_radii =
        0.8 * SlabExtents(canonical_body_, shell.top_y, 0.02, center);
    const double clearance = skirt   ? 0.06 + 0.05 * loose
                             : dress ? 0.08 + 0.05 * loose
                                     : 0.03 + 0.04 * loose;
    shell.hem_radii = SlabExtents(canonical_body_, shell.hem_y, 0.04, center) +
                      Vector2d::Constant(clearance + 0.5 * shell.thickness);
    shell.hem_wave = (skirt ? 0.015 : dress ? 0.02 : 0.006) * loose;
    shell.wave_phase = phase(random);
    // The dress's hem is below the knees, where the spread legs of the
    // canonical pose slant outwards: the clearance is measured from the
    // body, not from the slab's extents.
    if (dress) GrowHemToClear(body_distance, clearance, &shell);
    geometry_.has_hem = true;
    geometry_.hem_top_y = shell.top_y;
    geometry_.hem_y = shell.hem_y;
    geometry_.hem_center = center;
    geometry_.hem_radii = shell.hem_radii;
  }

  // Head: the bounding box of the body above the head joint.
  Vector3d head_min = Vector3d::Constant(1e9), head_max = -head_min;
  for (const Vector3d& v : canonical_body_.vertices) {
    if (v.y() < head.y() || std::abs(v.x() - head.x()) > 0.15) continue;
    head_min = head_min.cwiseMin(v);
    head_max = head_max.cwiseMax(v);
  }
  const Vector3d head_center = 0.5 * (head_min + head_max);
  const Vector3d head_radii = 0.5 * (head_max - head_min);
  const double hair_phase1 = phase(random), hair_phase2 = phase(random);
  const bool hair = options_.hair;
  const double hair_volume = 0.015 + 0.01 * loose;
  const double neck_radius =
      SlabExtents(
          canonical_body_, neck.y() + 0.05, 0.01, Vector2d(neck.x(), neck.z()))
          .minCoeff();

  const double layer = options_.layer_thickness;
  const auto field = [&](const Vector3d& p) {
    double d = body_distance.SignedDistance(p) - layer;
    if (skirt || jacket || dress) d = SmoothMin(d, shell.Distance(p), 0.01);
    if (jacket) {
      // Collar: a torus around the neck; hood: a flattened ellipsoid lying on
      // the upper back behind the collar.
      const Vector2d radial(p.x() - neck.x(), p.z() - neck.z());
      const double major = neck_radius + 0.012;
      const double minor = 0.028 + 0.012 * loose;
      const Vector2d q(radial.norm() - major, p.y() - (neck.y() + 0.01));
      const double collar = q.norm() - minor;
      const double hood = EllipsoidDistance(
          p,
          neck + Vector3d(0, -0.04, -0.07 - 0.015 * loose),
          Vector3d(0.12, 0.09, 0.045) * (0.85 + 0.15 * loose));
      d = SmoothMin(d, SmoothMin(collar, hood, 0.03), 0.02);
    }
    if (hair) {
      // A bumpy ellipsoid around the back and top of the head (cut off in
      // front of the ears so the face stays free).
      const Vector3d q = p - head_center;
      const double azimuth = std::atan2(q.x(), -q.z());
      const double elevation = std::atan2(q.y(), Vector2d(q.x(), q.z()).norm());
      const double bump = 1.0 + 0.06 * std::sin(3 * azimuth + hair_phase1) *
                                    std::cos(2 * elevation + hair_phase2);
      const Vector3d radii =
          (head_radii + Vector3d(hair_volume, hair_volume, hair_volume)) * bump;
      double hair_distance =
          EllipsoidDistance(p, head_center + Vector3d(0, 0.012, -0.018), radii);
      if (skirt || dress) {
        // Longer hair falling on the neck.
        hair_distance =
            SmoothMin(hair_distance,
                      EllipsoidDistance(p,
                                        head_center + Vector3d(0, -0.08, -0.07),
                                        Vector3d(0.08, 0.12, 0.045)),
                      0.03);
      }
      hair_distance = std::max(
          hair_distance, p.z() - (head_center.z() + 0.3 * head_radii.z()));
      d = SmoothMin(d, hair_distance, 0.015);
    }
    return d;
  };

  Vector3d min_corner, max_corner;
  canonical_body_.BoundingBox(&min_corner, &max_corner);
  if (geometry_.has_hem) {
    const Vector2d r = shell.hem_radii + Vector2d::Constant(0.05);
    min_corner = min_corner.cwiseMin(
        Vector3d(center.x() - r.x(), shell.hem_y - 0.05, center.y() - r.y()));
    max_corner = max_corner.cwiseMax(
        Vector3d(center.x() + r.x(), shell.hem_y, center.y() + r.y()));
  }
  const double pad = 0.06 + 3 * options_.voxel_size;
  IsoSurfaceGrid grid;
  grid.voxel_size = options_.voxel_size;
  grid.min_corner = min_corner - Vector3d::Constant(pad);
  const Vector3d size = max_corner - min_corner + Vector3d::Constant(2 * pad);
  for (int axis = 0; axis < 3; ++axis) {
    grid.resolution[axis] =
        static_cast<int>(std::ceil(size[axis] / grid.voxel_size)) + 1;
  }
  canonical_mesh_ = ExtractIsoSurface(field, grid);
  KeepLargestComponent(&canonical_mesh_);
  TaubinSmooth(options_.smoothing_iterations, &canonical_mesh_);
  canonical_mesh_.ComputeVertexNormals();
  LOG(INFO) << "clothed subject: " << canonical_mesh_.num_vertices()
            << " vertices, " << canonical_mesh_.num_faces() << " faces";
}

void ClothedSubject::BuildWeightsAndDeformation(
    const MeshDistanceField* body_distance_field) {
  const int num_vertices = canonical_mesh_.num_vertices();
  canonical_normals_ = canonical_mesh_.vertex_normals;
  swing_.assign(num_vertices, 0.0);
  swing_left_.assign(num_vertices, 0.5);
  if (options_.garment == GarmentType::kNone) {
    weights_ = poser_.model().skinning_weights;
  } else {
    // Weights of the nearest canonical body point (barycentric within its
    // face).
    const Eigen::MatrixXd& body_weights = poser_.model().skinning_weights;
    CHECK(body_distance_field != nullptr);
    const MeshDistanceField& body_distance = *body_distance_field;
    weights_.resize(num_vertices, kNumJoints);
    std::vector<double> pelvis_blend(num_vertices, 0.0);
    attached_face_.assign(num_vertices, 0);
    attached_barycentric_.assign(num_vertices, Vector3d::Zero());
    canonical_face_frames_.resize(canonical_body_.num_faces());
    for (int f = 0; f < canonical_body_.num_faces(); ++f) {
      canonical_face_frames_[f] = FaceFrame(canonical_body_, f);
    }
    ParallelFor(0, num_vertices, [&](int64_t v) {
      const Vector3d& p = canonical_mesh_.vertices[v];
      const MeshDistanceField::Closest closest = body_distance.ClosestPoint(p);
      const Eigen::Vector3i& face = canonical_body_.faces[closest.face];
      const Vector3d a = canonical_body_.vertices[face[0]];
      const Vector3d b = canonical_body_.vertices[face[1]];
      const Vector3d c = canonical_body_.vertices[face[2]];
      const Vector3d n = (b - a).cross(c - a);
      Vector3d barycentric(1.0 / 3, 1.0 / 3, 1.0 / 3);
      if (n.squaredNorm() > 1e-20) {
        const Vector3d& q = closest.point;
        barycentric = Vector3d((b - q).cross(c - q).dot(n),
                               (c - q).cross(a - q).dot(n),
                               (a - q).cross(b - q).dot(n)) /
                      n.squaredNorm();
        barycentric = barycentric.cwiseMax(0.0);
        barycentric /= barycentric.sum();
      }
      attached_face_[v] = closest.face;
      attached_barycentric_[v] = barycentric;
      Eigen::RowVectorXd w = barycentric[0] * body_weights.row(face[0]) +
                             barycentric[1] * body_weights.row(face[1]) +
                             barycentric[2] * body_weights.row(face[2]);
      if (geometry_.has_hem && p.y() < geometry_.hem_top_y) {
        double lower = 0;
        for (int bone : kLowerBodyBones) lower += w[bone];
        if (lower > 0.5) {
          // Far from the body inside the skirt / hem: follow the pelvis, so
          // the cloth between the legs does not tear when they part.
          pelvis_blend[v] = SmoothStep(0.012, 0.04, closest.distance);
          const double t =
              std::clamp((geometry_.hem_top_y - p.y()) /
                             (geometry_.hem_top_y - geometry_.hem_y),
                         0.0,
                         1.0);
          swing_[v] = pelvis_blend[v] * std::pow(t, 1.5);
          w *= 1.0 - pelvis_blend[v];
          w[kPelvis] += pelvis_blend[v];
        }
      }
      weights_.row(v) = w / w.sum();
      swing_left_[v] =
          SmoothStep(-0.12, 0.12, p.x() - geometry_.hem_center.x());
    });
    // Smooth weights, swing and the skinning blend over the mesh: the blend
    // zones widen and the skinning has no seams where the nearest body part
    // changes.
    skinning_blend_ = std::move(pelvis_blend);
    const std::vector<std::vector<int>> neighbours =
        VertexNeighbours(canonical_mesh_);
    for (int iteration = 0; iteration < 6; ++iteration) {
      Eigen::MatrixXd smoothed = weights_;
      std::vector<double> swing = swing_;
      std::vector<double> blend = skinning_blend_;
      for (int v = 0; v < num_vertices; ++v) {
        if (neighbours[v].empty()) continue;
        Eigen::RowVectorXd sum = Eigen::RowVectorXd::Zero(kNumJoints);
        double swing_sum = 0, blend_sum = 0;
        for (int u : neighbours[v]) {
          sum += weights_.row(u);
          swing_sum += swing_[u];
          blend_sum += skinning_blend_[u];
        }
        const double inverse = 1.0 / neighbours[v].size();
        smoothed.row(v) = 0.5 * weights_.row(v) + 0.5 * inverse * sum;
        swing[v] = 0.5 * swing_[v] + 0.5 * inverse * swing_sum;
        blend[v] = 0.5 * skinning_blend_[v] + 0.5 * inverse * blend_sum;
      }
      weights_ = std::move(smoothed);
      swing_ = std::move(swing);
      skinning_blend_ = std::move(blend);
    }
  }

  // Wrinkle zones around elbows and knees.
  std::mt19937_64 random(options_.seed + 17);
  std::uniform_real_distribution<double> phase(0.0, 2.0 * M_PI);
  wrinkle_phase_.clear();
  wrinkles_.clear();
  if (options_.garment == GarmentType::kNone) return;
  constexpr double kRadius = 0.18;
  for (size_t j = 0; j < kWrinkleJoints.size(); ++j) {
    wrinkle_phase_.push_back(phase(random));
    const int joint = kWrinkleJoints[j];
    const int parent = poser_.model().parents[joint];
    const Vector3d position = JointPosition(skeleton_, joint);
    const Vector3d axis =
        (JointPosition(skeleton_, kWrinkleChildren[j]) - position).normalized();
    for (int v = 0; v < num_vertices; ++v) {
      const Vector3d offset = canonical_mesh_.vertices[v] - position;
      const double distance = offset.norm();
      if (distance > kRadius) continue;
      const double limb = weights_(v, joint) + weights_(v, parent);
      if (limb < 0.3) continue;
      const double falloff = SmoothStep(0.0, 1.0, 1.0 - distance / kRadius);
      wrinkles_.push_back({v,
                           static_cast<int>(j),
                           falloff * std::min(1.0, limb),
                           offset.dot(axis)});
    }
  }
}

std::vector<Vector3d> ClothedSubject::DeformedCanonicalVertices(
    const PoseVector& pose) const {
  std::vector<Vector3d> vertices = canonical_mesh_.vertices;
  if (options_.garment == GarmentType::kNone) return vertices;
  // Wrinkles: outward only, so the cloth never moves into the body.
  const double amplitude =
      options_.wrinkle_amplitude * (0.5 + 0.5 * options_.looseness);
  for (const Wrinkle& wrinkle : wrinkles_) {
    const int joint = kWrinkleJoints[wrinkle.joint];
    const double bend =
        std::min(pose.segment<3>(3 * joint).norm() / (0.5 * M_PI), 1.5);
    if (bend == 0) continue;
    const double wave = 0.5 + 0.5 * std::sin(2.0 * M_PI * wrinkle.along /
                                                 options_.wrinkle_wavelength +
                                             wrinkle_phase_[wrinkle.joint]);
    vertices[wrinkle.vertex] += amplitude * bend * wave * wrinkle.weight *
                                canonical_normals_[wrinkle.vertex];
  }
  // Hem swing: rotate about the waist (x axis through the top of the shell)
  // by a fraction of the nearer thigh's flexion.
  if (geometry_.has_hem && options_.hem_swing != 0) {
    const double left = HipFlexion(pose, kLeftHip);
    const double right = HipFlexion(pose, kRightHip);
    const Vector3d pivot(geometry_.hem_center.x(),
                         geometry_.hem_top_y,
                         geometry_.hem_center.y());
    for (size_t v = 0; v < vertices.size(); ++v) {
      if (swing_[v] < 1e-4) continue;
      const double flexion =
          swing_left_[v] * left + (1.0 - swing_left_[v]) * right;
      const double angle = options_.hem_swing * swing_[v] * flexion;
      vertices[v] = pivot + Eigen::AngleAxisd(-angle, Vector3d::UnitX()) *
                                (vertices[v] - pivot);
    }
  }
  return vertices;
}

TriangleMesh ClothedSubject::PosedMesh(const PoseVector& pose,
                                       const Vector3d& translation) const {
  if (options_.garment == GarmentType::kNone) {
    return poser_.PosedMesh(pose, translation);
  }
  const BoneTransforms<double> bones = skeleton_.Bones(pose, translation);
  const TriangleMesh body = poser_.PosedMesh(pose, translation);
  const std::vector<Vector3d> canonical = DeformedCanonicalVertices(pose);
  TriangleMesh mesh;
  mesh.faces = canonical_mesh_.faces;
  mesh.vertices.resize(canonical.size());
  for (size_t v = 0; v < canonical.size(); ++v) {
    Eigen::Matrix<double, 3, 4> blended = Eigen::Matrix<double, 3, 4>::Zero();
    for (int i = 0; i < kNumJoints; ++i) {
      const double w = weights_(v, i);
      if (w != 0) blended += w * bones[i];
    }
    const Vector3d skinned =
        blended.leftCols<3>() * canonical[v] + blended.col(3);
    const double blend = skinning_blend_[v];
    if (blend >= 1.0) {
      mesh.vertices[v] = skinned;
      continue;
    }
    const int face = attached_face_[v];
    const Eigen::Vector3i& corners = canonical_body_.faces[face];
    const Vector3d& b = attached_barycentric_[v];
    const Vector3d canonical_point =
        b[0] * canonical_body_.vertices[corners[0]] +
        b[1] * canonical_body_.vertices[corners[1]] +
        b[2] * canonical_body_.vertices[corners[2]];
    const Vector3d posed_point = b[0] * body.vertices[corners[0]] +
                                 b[1] * body.vertices[corners[1]] +
                                 b[2] * body.vertices[corners[2]];
    const Vector3d attached =
        posed_point +
        FaceFrame(body, face) * (canonical_face_frames_[face].transpose() *
                                 (canonical[v] - canonical_point));
    mesh.vertices[v] = blend * skinned + (1.0 - blend) * attached;
  }
  return mesh;
}

bool IsClosedOrientedManifold(const TriangleMesh& mesh) {
  std::map<std::pair<int, int>, int> directed_edges;
  for (const Eigen::Vector3i& face : mesh.faces) {
    if (face[0] == face[1] || face[1] == face[2] || face[2] == face[0]) {
      return false;
    }
    for (int k = 0; k < 3; ++k) {
      if (++directed_edges[{face[k], face[(k + 1) % 3]}] > 1) return false;
    }
  }
  for (const auto& [edge, count] : directed_edges) {
    if (directed_edges.count({edge.second, edge.first}) == 0) return false;
  }
  return !mesh.faces.empty();
}

}  // namespace pina
