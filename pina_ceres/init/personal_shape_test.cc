#include "pina_ceres/init/personal_shape.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/geometry/surface_sampling.h"
#include "pina_ceres/init/init_test_util.h"
#include "pina_ceres/init/personal_shape_residuals.h"
#include "pina_ceres/synth/clothed_subject.h"
#include "pina_ceres/synth/synthetic_sequence.h"
#include "pina_ceres/util/file.h"
#include "tests/test_util.h"

namespace pina {
namespace {

using init_testing::LoadSyntheticFrames;

const BodyModel& Body() {
  static const BodyModel body = MakeDefaultBody();
  return body;
}

// Six frames of a walk turning by 150 degrees (front to nearly the back),
// 320 x 288 clean depth.
SyntheticSequenceOptions Sequence(const std::string& subject) {
  SyntheticSequenceOptions options;
  const PoseSequence walk = MakeProceduralMotion("walk", 24, 180);
  for (int f = 0; f < 24; f += 4) {
    options.poses.poses.push_back(walk.poses[f]);
    options.poses.translations.push_back(walk.translations[f]);
  }
  options.camera = kAzureKinectNfovBinned;
  options.subject = ClothedSubjectPreset(subject);
  options.noise = SensorNoisePreset("clean");
  options.write_gt_meshes = false;
  return options;
}

std::vector<FramePose> FramePoses(const PoseSequence& poses) {
  std::vector<FramePose> result(poses.num_frames());
  for (int f = 0; f < poses.num_frames(); ++f) {
    result[f].pose = poses.poses[f];
    result[f].translation = poses.translations[f];
  }
  return result;
}

// A subject beyond the default body's betas' reach: the default body with
// legs 10% longer (everything below the hip joints stretched vertically about
// their height), arms 8% shorter (everything beyond the shoulder joints
// above the waist compressed along x about them), its joints moved alike, and
// a belly (a smooth bump of 2.5 cm along the surface normal, 7 cm wide). This
// is not the fit's own parametrisation (which stretches along the bones and
// blends across the joints with the skinning weights).
struct Proportions {
  BodyModel body;
  RestJoints joints;
  std::vector<int> belly;  // Vertices within 10 cm of the bump's centre.
};

constexpr double kBellyHeight = 0.025;
constexpr double kBellyWidth = 0.07;

Eigen::Vector3d Reproportion(Eigen::Vector3d p,
                             double hip_y,
                             double shoulder_x) {
  if (p.y() < hip_y) p.y() = hip_y + 1.10 * (p.y() - hip_y);
  if (std::abs(p.x()) > shoulder_x && p.y() > 0.0) {
    const double side = p.x() > 0 ? 1.0 : -1.0;
    p.x() = side * (shoulder_x + 0.92 * (std::abs(p.x()) - shoulder_x));
  }
  return p;
}

Proportions LongLegsShortArmsAndABelly() {
  Proportions truth;
  truth.body = Body();
  const RestJoints rest = ComputeRestJoints(Body(), Eigen::VectorXd());
  const double hip_y = rest(1, 1);
  const double shoulder_x = rest(16, 0);
  TriangleMesh mesh;
  for (int v = 0; v < Body().num_vertices(); ++v) {
    mesh.vertices.push_back(Body().v_template.row(v).transpose());
  }
  for (int f = 0; f < Body().faces.rows(); ++f) {
    mesh.faces.push_back(Body().faces.row(f).transpose());
  }
  mesh.ComputeVertexNormals();
  // The belly: the front-most vertex near the midline between the hips and
  // spine2.
  int center = 0;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const Eigen::Vector3d& p = mesh.vertices[v];
    if (std::abs(p.x()) < 0.03 && p.y() > rest(1, 1) && p.y() < rest(6, 1) &&
        p.z() > mesh.vertices[center].z()) {
      center = v;
    }
  }
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    const double d = (mesh.vertices[v] - mesh.vertices[center]).norm();
    Eigen::Vector3d p = mesh.vertices[v];
    if (d < 3 * kBellyWidth) {
      p += kBellyHeight * std::exp(-0.5 * d * d / (kBellyWidth * kBellyWidth)) *
           mesh.vertex_normals[v].normalized();
    }
    if (d < 0.10) truth.belly.push_back(v);
    truth.body.v_template.row(v) =
        Reproportion(p, hip_y, shoulder_x).transpose();
  }
  for (int j = 0; j < kNumJoints; ++j) {
    truth.joints.row(j) =
        Reproportion(rest.row(j).transpose(), hip_y, shoulder_x).transpose();
  }
  truth.body.j_regressor = RefitJointRegressor(
      Body().j_regressor, truth.body.v_template, truth.joints);
  truth.body.source = "long legs, short arms, a belly";
  return truth;
}

double MeanDistance(const Eigen::MatrixXd& a, const Eigen::MatrixXd& b) {
  return (a - b).rowwise().norm().mean();
}

// Mean vertex and joint distance of `body` at betas 0 to `truth` over the
// frames' poses.
struct PosedErrors {
  double vertices = 0;
  double joints = 0;
};
PosedErrors ComparePosed(const BodyModel& body,
                         const BodyModel& truth,
                         const std::vector<FramePose>& poses) {
  const BodyPoser poser(body, Eigen::VectorXd());
  const BodyPoser true_poser(truth, Eigen::VectorXd());
  PosedErrors errors;
  for (const FramePose& pose : poses) {
    BoneTransforms<double> a, b;
    const Eigen::MatrixXd x =
        poser.PoseVertices(pose.pose, pose.translation, &a);
    const Eigen::MatrixXd y =
        true_poser.PoseVertices(pose.pose, pose.translation, &b);
    errors.vertices += MeanDistance(x, y) / poses.size();
    for (int j = 0; j < kNumJoints; ++j) {
      const Eigen::Vector3d ja =
          a[j].leftCols<3>() * poser.rest_joints().row(j).transpose() +
          a[j].col(3);
      const Eigen::Vector3d jb =
          b[j].leftCols<3>() * true_poser.rest_joints().row(j).transpose() +
          b[j].col(3);
      errors.joints += (ja - jb).norm() / (kNumJoints * poses.size());
    }
  }
  return errors;
}

PersonalShapeOptions TestOptions() {
  PersonalShapeOptions options;
  options.verbose = true;
  return options;
}

// Errors of the personalised body against the truth, with the betas-only
// body's for reference (printed).
void ExpectProportionsRecovered(const Proportions& truth,
                                const PersonalShape& shape,
                                const std::vector<FramePose>& poses,
                                double belly_factor) {
  const BodyModel personal = PersonalizedBody(Body(), Eigen::VectorXd(), shape);
  const double rest_before =
      MeanDistance(Body().v_template, truth.body.v_template);
  const double rest_after =
      MeanDistance(personal.v_template, truth.body.v_template);
  const double joints_before =
      MeanDistance(ComputeRestJoints(Body(), Eigen::VectorXd()), truth.joints);
  const double joints_after = MeanDistance(
      ComputeRestJoints(personal, Eigen::VectorXd()), truth.joints);
  const auto belly_error = [&](const Eigen::MatrixXd& vertices) {
    double sum = 0;
    for (int v : truth.belly) {
      sum += (vertices.row(v) - truth.body.v_template.row(v)).norm();
    }
    return sum / truth.belly.size();
  };
  const double belly_before = belly_error(Body().v_template);
  const double belly_after = belly_error(personal.v_template);
  const PosedErrors posed_before = ComparePosed(Body(), truth.body, poses);
  const PosedErrors posed_after = ComparePosed(personal, truth.body, poses);
  std::printf(
      "rest v2v %.1f -> %.1f mm, rest joints %.1f -> %.1f mm; posed v2v %.1f "
      "-> %.1f mm, posed joints %.1f -> %.1f mm; belly (%zu vertices) %.1f "
      "-> %.1f mm; fit rms %.1f -> %.1f mm, %.2f s\n",
      1e3 * rest_before,
      1e3 * rest_after,
      1e3 * joints_before,
      1e3 * joints_after,
      1e3 * posed_before.vertices,
      1e3 * posed_after.vertices,
      1e3 * posed_before.joints,
      1e3 * posed_after.joints,
      truth.belly.size(),
      1e3 * belly_before,
      1e3 * belly_after,
      1e3 * shape.rms_before,
      1e3 * shape.rms_after,
      shape.seconds);
  std::printf("bone scales:");
  for (int j = 1; j < kNumJoints; ++j) {
    std::printf(" %s %.3f", kJointNames[j], shape.bone_scales[j]);
  }
  std::printf("\nlargest offset %.1f mm\n",
              1e3 * shape.vertex_offsets.rowwise().norm().maxCoeff());
  EXPECT_LT(rest_after, 0.5 * rest_before);
  EXPECT_LT(joints_after, 0.5 * joints_before);
  EXPECT_LT(posed_after.vertices, 0.5 * posed_before.vertices);
  EXPECT_LT(posed_after.joints, 0.5 * posed_before.joints);
  EXPECT_LT(belly_after, belly_factor * belly_before);
  EXPECT_LT(shape.rms_after, shape.rms_before);
  // Thighs and shins 10% longer (within 3%), upper and lower arms 8% shorter
  // (within 5%: the hands' offsets take part of it).
  for (int j : {4, 5, 7, 8}) {
    EXPECT_NEAR(shape.bone_scales[j], 1.10, 0.03) << kJointNames[j];
  }
  for (int j : {18, 19, 20, 21}) {
    EXPECT_NEAR(shape.bone_scales[j], 0.92, 0.05) << kJointNames[j];
  }
}

// The personal shape of the default body (betas 0) fitted to every frame of
// `sequence`, at its true poses.
PersonalShape FitEveryFrame(const std::vector<FrameObservation>& frames,
                            const SyntheticSequenceOptions& sequence,
                            const PersonalShapeOptions& options) {
  return FitPersonalShape(Body(),
                          Eigen::VectorXd(),
                          frames,
                          FramePoses(sequence.poses),
                          std::vector<bool>(frames.size(), true),
                          sequence.camera,
                          SyntheticCamFromWorld(sequence),
                          options);
}

// Depth frames of a naked subject the betas cannot reach, with its poses
// known (betas 0, the truth's own).
TEST(FitPersonalShape, RecoversProportionsTheBetasCannotReach) {
  const Proportions truth = LongLegsShortArmsAndABelly();
  const SyntheticSequenceOptions sequence = Sequence("naked");
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(truth.body, sequence, dir);
  const PersonalShapeOptions options = TestOptions();
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  const std::vector<FramePose> poses = FramePoses(sequence.poses);
  const PersonalShape shape = FitEveryFrame(frames, sequence, options);
  ASSERT_EQ(shape.frames_used.size(), frames.size());
  // Measured (clean depth): belly 15.4 -> 7.2 mm.
  ExpectProportionsRecovered(truth, shape, poses, 0.6);
}

// The same subject with Kinect-like depth noise, as pina_init fits a naked
// subject (clothing_aware false): the proportions are recovered and the fit
// error drops. With the clothing-aware weights, noise outside the body pulls
// less than noise inside it, so that fit ends thinner and its error higher.
TEST(FitPersonalShape, NakedFitOfNoisyDepthDoesNotShrinkTheBody) {
  const Proportions truth = LongLegsShortArmsAndABelly();
  SyntheticSequenceOptions sequence = Sequence("naked");
  sequence.noise = SensorNoisePreset("kinect");
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(truth.body, sequence, dir);
  PersonalShapeOptions options = TestOptions();
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  const std::vector<FramePose> poses = FramePoses(sequence.poses);
  const auto fit = [&](bool clothing_aware) {
    options.clothing_aware = clothing_aware;
    return FitEveryFrame(frames, sequence, options);
  };
  const PersonalShape naked = fit(false);
  const PersonalShape clothed = fit(true);
  // The mean offset along the outward rest normals (negative: thinner).
  TriangleMesh rest =
      BodyPoser(Body(), Eigen::VectorXd())
          .PosedMesh(PoseVector::Zero(), Eigen::Vector3d::Zero());
  rest.ComputeVertexNormals();
  const auto mean_height = [&](const PersonalShape& shape) {
    double sum = 0;
    for (int v = 0; v < Body().num_vertices(); ++v) {
      sum +=
          shape.vertex_offsets.row(v).dot(rest.vertex_normals[v].transpose());
    }
    return sum / Body().num_vertices();
  };
  std::printf(
      "noisy depth: fit rms %.2f -> %.2f mm (naked), %.2f mm (clothing "
      "aware); mean offset height %.2f mm (naked), %.2f mm (clothing aware)\n",
      1e3 * naked.rms_before,
      1e3 * naked.rms_after,
      1e3 * clothed.rms_after,
      1e3 * mean_height(naked),
      1e3 * mean_height(clothed));
  ExpectProportionsRecovered(truth, naked, poses, 0.7);
  EXPECT_LT(naked.rms_after, clothed.rms_after);
  EXPECT_GT(mean_height(naked), mean_height(clothed));
}

// The same subject observed as whole surfaces (scans: no camera, every body
// vertex may be pulled); an unusable frame and one marked unused are skipped.
TEST(FitPersonalShape, RecoversProportionsFromWholeSurfaces) {
  const Proportions truth = LongLegsShortArmsAndABelly();
  const SyntheticSequenceOptions sequence = Sequence("naked");
  const std::vector<FramePose> poses = FramePoses(sequence.poses);
  const BodyPoser poser(truth.body, Eigen::VectorXd());
  std::vector<FrameObservation> frames(poses.size());
  for (size_t f = 0; f < poses.size(); ++f) {
    frames[f].name = "scan " + std::to_string(f);
    frames[f].whole_surface = true;
    if (f == 1) continue;  // No points: unusable.
    frames[f].points =
        SampleSurface(
            poser.PosedMesh(poses[f].pose, poses[f].translation), 2000, f + 1)
            .points;
  }
  std::vector<bool> use(frames.size(), true);
  use[2] = false;
  // Whole surfaces lengthen the shins more slowly (measured with the default
  // 6 x 2 iterations: shin scale 1.04, rest v2v 7.5 mm).
  PersonalShapeOptions options = TestOptions();
  options.outer_iterations = 8;
  options.inner_iterations = 3;
  const PersonalShape shape = FitPersonalShape(Body(),
                                               Eigen::VectorXd(),
                                               frames,
                                               poses,
                                               use,
                                               sequence.camera,
                                               SyntheticCamFromWorld(sequence),
                                               options);
  EXPECT_EQ(shape.frames_used, std::vector<int>({0, 3, 4, 5}));
  // Measured: belly 15.4 -> 8.2 mm.
  ExpectProportionsRecovered(truth, shape, poses, 0.6);
}

// Vertices whose dominant skinning joint is one of `joints`.
std::vector<int> VerticesOf(const std::vector<int>& joints) {
  std::vector<int> vertices;
  for (int v = 0; v < Body().num_vertices(); ++v) {
    int dominant = 0;
    Body().skinning_weights.row(v).maxCoeff(&dominant);
    if (std::find(joints.begin(), joints.end(), dominant) != joints.end()) {
      vertices.push_back(v);
    }
  }
  return vertices;
}

// A naked body inside a wide skirt (and hair): the personalised body must not
// grow into the skirt. Measured against the true (naked, default) body.
TEST(FitPersonalShape, DoesNotGrowIntoAWideSkirt) {
  const SyntheticSequenceOptions sequence = Sequence("skirt");
  const ClothedSubject subject(Body(), Eigen::VectorXd(), sequence.subject);
  const std::string dir = MakeTestDir();
  WriteSyntheticSequence(subject, sequence, dir);
  const PersonalShapeOptions options = TestOptions();
  const std::vector<FrameObservation> frames =
      LoadSyntheticFrames(dir, sequence, options.max_points);
  const auto fit = [&](const PersonalShapeOptions& fit_options) {
    return FitEveryFrame(frames, sequence, fit_options);
  };
  // Pelvis, thighs and the lower spine: what the skirt covers.
  const std::vector<int> covered = VerticesOf({0, 1, 2, 3});
  // The covered vertices' largest and mean offset, and their largest
  // distance to the truth in the rest pose (offsets and bone scales).
  struct Growth {
    double largest = 0;
    double mean = 0;
    double rest_error = 0;
  };
  const auto growth = [&](const PersonalShape& shape) {
    const Eigen::MatrixXd rest =
        PersonalRestVertices(Body(), Eigen::VectorXd(), shape);
    Growth result;
    for (int v : covered) {
      const double offset = shape.vertex_offsets.row(v).norm();
      result.largest = std::max(result.largest, offset);
      result.mean += offset / covered.size();
      result.rest_error = std::max(
          result.rest_error, (rest.row(v) - Body().v_template.row(v)).norm());
    }
    return result;
  };
  const PersonalShape shape = fit(options);
  const Growth grown = growth(shape);
  const double mean_error =
      MeanDistance(PersonalRestVertices(Body(), Eigen::VectorXd(), shape),
                   Body().v_template);
  std::printf(
      "skirt: covered vertices' offsets largest %.1f mm, mean %.1f mm, "
      "largest rest-shape error %.1f mm; all vertices' mean rest error %.1f "
      "mm; fit rms %.1f -> %.1f mm, %.2f s\n",
      1e3 * grown.largest,
      1e3 * grown.mean,
      1e3 * grown.rest_error,
      1e3 * mean_error,
      1e3 * shape.rms_before,
      1e3 * shape.rms_after,
      shape.seconds);
  std::printf("bone scales:");
  for (int j = 1; j < kNumJoints; ++j) {
    std::printf(" %s %.3f", kJointNames[j], shape.bone_scales[j]);
  }
  std::printf("\nlargest offset per dominant joint (mm):");
  std::array<double, kNumJoints> by_joint{};
  for (int v = 0; v < Body().num_vertices(); ++v) {
    int dominant = 0;
    Body().skinning_weights.row(v).maxCoeff(&dominant);
    by_joint[dominant] =
        std::max(by_joint[dominant], shape.vertex_offsets.row(v).norm());
  }
  for (int j = 0; j < kNumJoints; ++j) {
    std::printf(" %s %.1f", kJointNames[j], 1e3 * by_joint[j]);
  }
  std::printf("\n");
  EXPECT_LT(grown.largest, 0.015);
  EXPECT_LT(grown.rest_error, 0.015);
  EXPECT_LT(grown.mean, 0.004);
  EXPECT_LT(mean_error, 0.004);

  // The same fit treating observations outside the body like those inside
  // (no asymmetry, no margin, nothing hidden) grows into the skirt.
  PersonalShapeOptions symmetric = options;
  symmetric.outer_iterations = 2;  // It grows from the first pass.
  symmetric.outside_weight = 1.0;
  symmetric.outside_robust_scale = symmetric.robust_scale;
  symmetric.clothing_margin = 0.3;
  symmetric.evidence.depth_tolerance = 10.0;
  const Growth absorbed = growth(fit(symmetric));
  std::printf(
      "skirt, symmetric data terms: covered offsets largest %.1f mm, mean "
      "%.1f mm, largest rest error %.1f mm\n",
      1e3 * absorbed.largest,
      1e3 * absorbed.mean,
      1e3 * absorbed.rest_error);
  EXPECT_GT(absorbed.mean, 3 * grown.mean);
  EXPECT_GT(absorbed.rest_error, 0.015);
}

// The personalised body is a complete body model: written and read back it
// regresses the fit's rest joints from its template and poses exactly like
// the fit's body (at betas 0; the fit's at its own betas).
TEST(PersonalizedBody, RoundTripsThroughTheNpzAndReproducesTheFitsBody) {
  const Eigen::VectorXd betas = RandomMatrix(kNumDefaultBodyBetas, 1, 0.7, 3);
  PersonalShape shape = IdentityPersonalShape(Body());
  shape.bone_scales.tail(kNumJoints - 1) +=
      RandomMatrix(kNumJoints - 1, 1, 0.05, 4);
  // A smooth field of offsets of up to 1 cm.
  for (int v = 0; v < Body().num_vertices(); ++v) {
    const Eigen::Vector3d x = Body().v_template.row(v).transpose();
    shape.vertex_offsets.row(v) =
        0.01 *
        Eigen::Vector3d(std::sin(6 * x.y()),
                        std::cos(5 * x.x()),
                        std::sin(4 * x.x() + 3 * x.y()))
            .transpose() /
        std::sqrt(3.0);
  }
  const BodyModel personal = PersonalizedBody(Body(), betas, shape);
  const std::string path = JoinPath(MakeTestDir(), "personal.npz");
  WriteBodyModel(path, personal);
  const BodyModel read = ReadBodyModel(path);

  const RestJoints joints = PersonalRestJoints(Body(), betas, shape);
  const Eigen::MatrixXd rest = PersonalRestVertices(Body(), betas, shape);
  EXPECT_EQ((read.v_template - rest).cwiseAbs().maxCoeff(), 0.0);
  const RestJoints regressed = ComputeRestJoints(read, Eigen::VectorXd());
  const double joint_error = (regressed - joints).rowwise().norm().maxCoeff();
  // The original regressor on the new template misses the joints by a few
  // millimetres (offsets near the joints move them).
  const RestJoints unrefitted = Body().j_regressor * rest;
  const double unrefitted_error =
      (unrefitted - joints).rowwise().norm().maxCoeff();
  std::printf("rest joints regressed: %.2g mm (original regressor: %.2f mm)\n",
              1e3 * joint_error,
              1e3 * unrefitted_error);
  EXPECT_LT(joint_error, 1e-9);
  EXPECT_GT(unrefitted_error, 1e-4);
  for (int j = 0; j < kNumJoints; ++j) {
    EXPECT_NEAR(read.j_regressor.row(j).sum(), 1.0, 1e-12) << kJointNames[j];
  }
  EXPECT_EQ(read.shapedirs, Body().shapedirs);
  EXPECT_EQ(read.skinning_weights, Body().skinning_weights);
  EXPECT_EQ(read.faces, Body().faces);

  // Posed: the read body at betas 0 against the fit's parametrisation at
  // `betas`.
  const PersonalShapeModel model(Body(), betas, MakeBoneScaleGroups(false));
  const std::vector<double> scales(shape.bone_scales.data() + 1,
                                   shape.bone_scales.data() + kNumJoints);
  const Eigen::Matrix<double, Eigen::Dynamic, 3, Eigen::RowMajor> offsets =
      shape.vertex_offsets;
  const PoseVector pose = RandomMatrix(kNumPoseParameters, 1, 0.3, 5);
  const Eigen::Vector3d translation(0.1, -0.2, 0.3);
  const PosedFrame frame(model, pose, translation);
  const std::vector<Eigen::Vector3d> expected =
      frame.PoseVertices(scales.data(), offsets.data());
  const Eigen::MatrixXd posed =
      BodyPoser(read, Eigen::VectorXd()).PoseVertices(pose, translation);
  double largest = 0;
  for (int v = 0; v < read.num_vertices(); ++v) {
    largest =
        std::max(largest, (posed.row(v).transpose() - expected[v]).norm());
  }
  EXPECT_LT(largest, 1e-9);
}

// A regressor row on a single vertex cannot be corrected on its own support:
// the 32 vertices nearest the target take the correction.
TEST(RefitJointRegressor, FallsBackToTheNearestVerticesForADegenerateRow) {
  Eigen::MatrixXd regressor = Body().j_regressor;
  regressor.row(15).setZero();
  regressor(15, 100) = 1.0;
  RestJoints joints = regressor * Body().v_template;
  joints.row(15) += Eigen::RowVector3d(0.01, -0.005, 0.002);
  const Eigen::MatrixXd refitted =
      RefitJointRegressor(regressor, Body().v_template, joints);
  const RestJoints regressed = refitted * Body().v_template;
  EXPECT_LT((regressed - joints).rowwise().norm().maxCoeff(), 1e-12);
  EXPECT_NEAR(refitted.row(15).sum(), 1.0, 1e-12);
  EXPECT_GE((refitted.row(15).array() != 0).count(), 32);
  // Rows that already regress their joint are kept.
  EXPECT_LT((refitted.row(3) - regressor.row(3)).norm(), 1e-12);
}

}  // namespace
}  // namespace pina
