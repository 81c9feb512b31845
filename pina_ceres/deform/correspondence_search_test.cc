// Tests of the correspondence search: all roots of a folded two-bone limb
// against an independent scan, the arm-against-torso case of the default
// body, round trips through forward skinning (field and grid), flags and
// residuals of invalid starts, equality of the batched and per-candidate
// paths, refinement and the minimum-SDF selection.
#include "pina_ceres/deform/correspondence_search.h"

#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <Eigen/Geometry>
#include <cmath>
#include <random>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/body/motion.h"
#include "pina_ceres/deform/body_skinning_field.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/util/parallel.h"
#include "tests/test_util.h"

namespace pina {
namespace {

// A limb along x with its joint at the origin: w_1 = sigmoid(x / width) on
// bone 1, w_0 = 1 - w_1 on bone 0, all other bones zero.
class FoldField : public SkinningField {
 public:
  explicit FoldField(double width) : width_(width) {}
  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override {
    weights->setZero(kNumJoints, points.cols());
    if (gradients != nullptr) {
      gradients->setZero(kNumWeightGradientRows, points.cols());
    }
    for (Eigen::Index p = 0; p < points.cols(); ++p) {
      const double s = 1.0 / (1.0 + std::exp(-points(0, p) / width_));
      (*weights)(0, p) = 1.0 - s;
      (*weights)(1, p) = s;
      if (gradients != nullptr) {
        const double ds = s * (1.0 - s) / width_;
        (*gradients)(0, p) = -ds;  // d w_0 / dx.
        (*gradients)(3, p) = ds;   // d w_1 / dx.
      }
    }
  }

 private:
  double width_;
};

// Bone 1 folds the x > 0 half of the limb by `angle` about z; bone 5 is far
// away (its starts land where no weight is) and the rest are the identity.
BoneTransforms<double> FoldBones(double angle) {
  BoneTransforms<double> bones;
  for (auto& bone : bones) bone = Eigen::Matrix<double, 3, 4>::Identity();
  bones[1].leftCols<3>() =
      Eigen::AngleAxisd(angle, Eigen::Vector3d::UnitZ()).toRotationMatrix();
  bones[5].col(3) = Eigen::Vector3d(0.0, 30.0, 0.0);
  return bones;
}

// The canonical limb region: roots outside it (LBS has more, far away in the
// blend zone x ~ 0, |y| > 0.7 here, like SNARF's spurious roots in empty space)
// are no body's surface.
bool InLimb(const Eigen::Vector3d& x) {
  return std::abs(x.x()) <= 1.2 && std::abs(x.y()) <= 0.45;
}

// All roots of F in the limb region of the z = 0 plane (F_z = z - x_d,z for
// rotations about z), by damped Newton from every node of a 2.5 cm lattice.
std::vector<Eigen::Vector3d> ScanLimbRoots(const ForwardSkinning& skinning,
                                           const Eigen::Vector3d& x_d) {
  std::vector<Eigen::Vector3d> roots;
  for (double u = -1.2; u <= 1.2; u += 0.025) {
    for (double v = -0.45; v <= 0.45; v += 0.025) {
      Eigen::Vector3d x(u, v, x_d.z());
      for (int step = 0; step < 60; ++step) {
        Eigen::Matrix3Xd y;
        Matrix9Xd jacobian;
        skinning.Deform(x, &y, &jacobian, nullptr);
        const Eigen::Map<const Eigen::Matrix3d> j(jacobian.data());
        const Eigen::Vector3d f = y.col(0) - x_d;
        if (f.norm() < 1e-13 || std::abs(j.determinant()) < 1e-12) break;
        Eigen::Vector3d dx = -j.inverse() * f;
        if (dx.norm() > 0.05) dx *= 0.05 / dx.norm();  // Damped: stay local.
        x += dx;
      }
      if ((skinning.Deform(x).col(0) - x_d).norm() > 1e-10 || !InLimb(x))
        continue;
      bool seen = false;
      for (const Eigen::Vector3d& r : roots) seen |= (r - x).norm() < 1e-6;
      if (!seen) roots.push_back(x);
    }
  }
  return roots;
}

TEST(CorrespondenceSearchTest, FindsEveryRootOfAFoldedLimb) {
  const FoldField field(0.08);
  const FieldSkinning skinning(field, FoldBones(150.0 * M_PI / 180.0));
  CorrespondenceOptions options;
  options.start_bones = {0, 1, 2, 5};  // 2 duplicates 0; 5 diverges.
  // Points of the x < 0 half of the limb: the x > 0 half folds back over them.
  Eigen::Matrix3Xd canonical(3, 40);
  for (int p = 0; p < canonical.cols(); ++p) {
    canonical.col(p) = Eigen::Vector3d(
        -0.9 + 0.6 * (p % 8) / 7.0, -0.15 + 0.075 * (p / 8), 0.0);
  }
  const Eigen::Matrix3Xd deformed = skinning.Deform(canonical);
  const Correspondences found =
      SearchCorrespondences(skinning, deformed, options);
  int two_root_points = 0;
  for (int p = 0; p < deformed.cols(); ++p) {
    const std::vector<Eigen::Vector3d> roots =
        ScanLimbRoots(skinning, deformed.col(p));
    ASSERT_GE(roots.size(), 1u) << p;
    two_root_points += roots.size() == 2 ? 1 : 0;
    for (const Eigen::Vector3d& root : roots) {
      bool hit = false;
      for (int s = 0; s < found.num_starts(); ++s) {
        hit |= found.valid(p, s) &&
               (found.canonical.col(found.index(p, s)) - root).norm() < 1e-5;
      }
      EXPECT_TRUE(hit) << "point " << p << " root " << root.transpose();
    }
    // No spurious or repeated valid candidate in the limb.
    int valid_in_limb = 0;
    for (int s = 0; s < found.num_starts(); ++s) {
      const int64_t c = found.index(p, s);
      if (!found.valid(p, s)) continue;
      EXPECT_LE(found.residual_norm[c], 1e-5);
      valid_in_limb += InLimb(found.canonical.col(c)) ? 1 : 0;
    }
    EXPECT_EQ(valid_in_limb, static_cast<int>(roots.size())) << p;
    EXPECT_EQ(found.status[found.index(p, 2)], CandidateStatus::kDuplicate);
    EXPECT_EQ(found.status[found.index(p, 3)], CandidateStatus::kDiverged);
  }
  EXPECT_GE(two_root_points, 30);
}

// Hides the concrete type, so the search takes its batched path.
class OpaqueSkinning : public ForwardSkinning {
 public:
  explicit OpaqueSkinning(const ForwardSkinning& inner)
      : ForwardSkinning(inner.bones()), inner_(inner) {}
  void Deform(const Eigen::Ref<const Eigen::Matrix3Xd>& canonical,
              Eigen::Matrix3Xd* deformed,
              Matrix9Xd* jacobians,
              Matrix9Xd* blended_rotations) const override {
    inner_.Deform(canonical, deformed, jacobians, blended_rotations);
  }

 private:
  const ForwardSkinning& inner_;
};

class BodySearchTest : public testing::Test {
 protected:
  static void SetUpTestSuite() {
    model_ = new BodyModel(MakeDefaultBody());
    poser_ = new BodyPoser(*model_, Eigen::VectorXd());
    skeleton_ = new CanonicalSkeleton(*poser_);
    field_ =
        new BodySkinningField(BodySkinningField::FromBody(*poser_, *skeleton_));
    canonical_ = new Eigen::MatrixXd(
        poser_->PoseVertices(DaPose(), Eigen::Vector3d::Zero()));
    grid_ = new SkinningWeightGrid(
        SkinningWeightGrid::Sample(*field_, ScaledBoundingBox(*canonical_)));
  }
  static void TearDownTestSuite() {
    delete grid_;
    delete canonical_;
    delete field_;
    delete skeleton_;
    delete poser_;
    delete model_;
  }

  // Canonical samples: vertices moved off the surface by up to ~3 cm.
  static Eigen::Matrix3Xd SamplePoints(int n, uint32_t seed) {
    std::mt19937 random(seed);
    std::uniform_int_distribution<int> vertex(0, canonical_->rows() - 1);
    std::normal_distribution<double> offset(0.0, 0.01);
    Eigen::Matrix3Xd points(3, n);
    for (int p = 0; p < n; ++p) {
      points.col(p) =
          canonical_->row(vertex(random)).transpose() +
          Eigen::Vector3d(offset(random), offset(random), offset(random));
    }
    return points;
  }

  // Fraction of points with a valid candidate within `tolerance` of the truth.
  static double FoundFraction(const Correspondences& found,
                              const Eigen::Matrix3Xd& truth,
                              double tolerance) {
    int hits = 0;
    for (int p = 0; p < found.num_points; ++p) {
      bool hit = false;
      for (int s = 0; s < found.num_starts(); ++s) {
        hit |= found.valid(p, s) &&
               (found.canonical.col(found.index(p, s)) - truth.col(p)).norm() <
                   tolerance;
      }
      hits += hit ? 1 : 0;
    }
    return static_cast<double>(hits) / found.num_points;
  }

  // Every candidate's reported residual is |F| at its reported point, and the
  // flags agree with the tolerances.
  static void ExpectConsistentFlags(const ForwardSkinning& skinning,
                                    const Eigen::Matrix3Xd& deformed,
                                    const Correspondences& found,
                                    const CorrespondenceOptions& options) {
    const Eigen::Matrix3Xd y = skinning.Deform(found.canonical);
    for (int p = 0; p < found.num_points; ++p) {
      for (int s = 0; s < found.num_starts(); ++s) {
        const int64_t c = found.index(p, s);
        const double norm = (y.col(c) - deformed.col(p)).norm();
        const CandidateStatus status = found.status[c];
        if (status == CandidateStatus::kDiverged)
          continue;  // Best iterate kept.
        EXPECT_NEAR(found.residual_norm[c], norm, 1e-9);
        if (status == CandidateStatus::kConverged ||
            status == CandidateStatus::kDuplicate) {
          EXPECT_LT(norm, options.converged_tolerance);
        } else {
          EXPECT_GE(norm, options.converged_tolerance);
        }
      }
    }
  }

  static BodyModel* model_;
  static BodyPoser* poser_;
  static CanonicalSkeleton* skeleton_;
  static BodySkinningField* field_;
  static Eigen::MatrixXd* canonical_;
  static SkinningWeightGrid* grid_;
};
BodyModel* BodySearchTest::model_ = nullptr;
BodyPoser* BodySearchTest::poser_ = nullptr;
CanonicalSkeleton* BodySearchTest::skeleton_ = nullptr;
BodySkinningField* BodySearchTest::field_ = nullptr;
Eigen::MatrixXd* BodySearchTest::canonical_ = nullptr;
SkinningWeightGrid* BodySearchTest::grid_ = nullptr;

TEST_F(BodySearchTest, RoundTripThroughTheBodyField) {
  const PoseSequence motion = MakeProceduralMotion("walk", 10, 60.0);
  const BoneTransforms<double> bones =
      skeleton_->Bones(motion.poses[4], motion.translations[4]);
  const FieldSkinning skinning(*field_, bones);
  const Eigen::Matrix3Xd truth = SamplePoints(400, 21);
  const Eigen::Matrix3Xd deformed = skinning.Deform(truth);
  CorrespondenceOptions options;
  const Correspondences found =
      SearchCorrespondences(skinning, deformed, options);
  // The rare miss is a fold (det J < 0 between the legs of the walk pose):
  // there |F| < 1e-5 only pins the root down to a millimetre.
  EXPECT_GE(FoundFraction(found, truth, 1e-4), 0.99);
  ExpectConsistentFlags(skinning, deformed, found, options);
}

TEST_F(BodySearchTest, RoundTripThroughTheGridBothPaths) {
  const PoseSequence motion = MakeProceduralMotion("squat", 10, 120.0);
  const BoneTransforms<double> bones =
      skeleton_->Bones(motion.poses[3], motion.translations[3]);
  const BlendedGridSkinning skinning(*grid_, bones);
  const Eigen::Matrix3Xd truth = SamplePoints(600, 22);
  const Eigen::Matrix3Xd deformed = skinning.Deform(truth);
  CorrespondenceOptions options;
  const Correspondences per_candidate =
      SearchCorrespondences(skinning, deformed, options);
  EXPECT_GE(FoundFraction(per_candidate, truth, 1e-4), 0.99);
  ExpectConsistentFlags(skinning, deformed, per_candidate, options);

  // The batched path runs the same iteration: the same candidates, up to
  // which of two equally good duplicates stays valid and to rounding (the
  // evaluation is compiled in another translation unit), which long-wandering
  // candidates amplify.
  options.chunk_size = 37;
  const Correspondences batched =
      SearchCorrespondences(OpaqueSkinning(skinning), deformed, options);
  const auto is_root = [](CandidateStatus status) {
    return status == CandidateStatus::kConverged ||
           status == CandidateStatus::kDuplicate;
  };
  for (size_t c = 0; c < batched.status.size(); ++c) {
    if (is_root(per_candidate.status[c])) {
      EXPECT_TRUE(is_root(batched.status[c])) << c;
      EXPECT_LT(
          (batched.canonical.col(c) - per_candidate.canonical.col(c)).norm(),
          per_candidate.iterations[c] < 20 ? 1e-9 : 1e-5);
    } else {
      EXPECT_EQ(batched.status[c], per_candidate.status[c]) << c;
    }
  }
  for (int p = 0; p < batched.num_points; ++p) {
    EXPECT_EQ(batched.num_valid(p), per_candidate.num_valid(p));
  }

  // Bounded to the grid's box: candidates wandering out are dropped (the grid
  // only extrapolates there, and spurious roots converge fast in its constant
  // extension); the true roots stay.
  CorrespondenceOptions bounded = options;
  bounded.canonical_box = grid_->lattice().box();
  const Correspondences in_box =
      SearchCorrespondences(skinning, deformed, bounded);
  EXPECT_GE(FoundFraction(in_box, truth, 1e-4), 0.99);
  int dropped = 0;
  for (int p = 0; p < in_box.num_points; ++p) {
    for (int s = 0; s < in_box.num_starts(); ++s) {
      const int64_t c = in_box.index(p, s);
      if (in_box.valid(p, s)) {
        EXPECT_TRUE(bounded.canonical_box.contains(in_box.canonical.col(c)));
      }
      dropped +=
          per_candidate.valid(p, s) &&
          !bounded.canonical_box.contains(per_candidate.canonical.col(c));
    }
    EXPECT_LE(in_box.num_valid(p), per_candidate.num_valid(p));
  }
  EXPECT_GT(dropped, 0);  // The unbounded search does return such roots.
  ExpectConsistentFlags(skinning, deformed, in_box, bounded);

  // Evaluation settings: all 24 starts, blended-rotation start Jacobian.
  options.start_bones = AllStartBones();
  options.initial_jacobian = InitialJacobian::kBlendedRotation;
  const Correspondences evaluation =
      SearchCorrespondences(skinning, deformed, options);
  EXPECT_GE(FoundFraction(evaluation, truth, 1e-4), 0.99);
  ExpectConsistentFlags(skinning, deformed, evaluation, options);
}

TEST_F(BodySearchTest, FindsArmAndTorsoPreimagesWhereTheyTouch) {
  // Left arm hanging down beside the torso (the canonical arm is horizontal),
  // skinned through the grid so that an exhaustive root scan is cheap.
  PoseVector pose = PoseVector::Zero();
  pose[3 * 16 + 2] = -1.25;
  const BoneTransforms<double> bones =
      skeleton_->Bones(pose, Eigen::Vector3d::Zero());
  const BlendedGridSkinning skinning(*grid_, bones);
  // Canonical points on the left side of the chest, which the arm now covers.
  std::vector<Eigen::Vector3d> chest;
  for (int v = 0; v < canonical_->rows() && chest.size() < 16; v += 3) {
    const Eigen::Vector3d x = canonical_->row(v).transpose();
    int bone;
    model_->skinning_weights.row(v).maxCoeff(&bone);
    if ((bone == 3 || bone == 6 || bone == 9) && x.x() > 0.1 && x.y() > 0.0 &&
        x.y() < 0.25 && std::abs(x.z()) < 0.05) {
      chest.push_back(x);
    }
  }
  ASSERT_GE(chest.size(), 8u);
  Eigen::Matrix3Xd truth(3, chest.size());
  for (size_t t = 0; t < chest.size(); ++t) truth.col(t) = chest[t];
  const Eigen::Matrix3Xd deformed = skinning.Deform(truth);
  const Correspondences found = SearchCorrespondences(skinning, deformed);

  // Ground truth: damped Newton from every node of a 2 cm lattice over the
  // canonical box where |F| < 3 cm, keeping roots within 5 cm of the canonical
  // body (roots in empty space are no surface and have a large SDF).
  const Eigen::AlignedBox3d box = ScaledBoundingBox(*canonical_);
  const Eigen::Vector3i dims =
      ((box.sizes() / 0.02).array().ceil().cast<int>() + 1).matrix();
  const GridLattice lattice = GridLattice::FromBox(box, dims);
  Eigen::Matrix3Xd nodes(3, lattice.num_nodes());
  for (int64_t n = 0; n < lattice.num_nodes(); ++n)
    nodes.col(n) = lattice.NodePosition(n);
  const Eigen::Matrix3Xd node_deformed = skinning.Deform(nodes);
  const auto near_body = [&](const Eigen::Vector3d& x) {
    return ((canonical_->rowwise() - x.transpose())
                .rowwise()
                .squaredNorm()
                .minCoeff()) < 0.05 * 0.05;
  };
  int two_root_points = 0;
  for (int p = 0; p < found.num_points; ++p) {
    std::vector<Eigen::Vector3d> roots;
    for (int64_t n = 0; n < lattice.num_nodes(); ++n) {
      if ((node_deformed.col(n) - deformed.col(p)).norm() > 0.03) continue;
      Eigen::Vector3d x = nodes.col(n), y;
      Eigen::Matrix3d jacobian;
      for (int step = 0; step < 30; ++step) {
        skinning.DeformPoint(x.data(), y.data(), &jacobian, nullptr);
        if ((y - deformed.col(p)).norm() < 1e-7) break;
        Eigen::Vector3d dx = -jacobian.inverse() * (y - deformed.col(p));
        if (dx.norm() > 0.02) dx *= 0.02 / dx.norm();
        x += dx;
      }
      skinning.DeformPoint(x.data(), y.data(), nullptr, nullptr);
      // The blended grid is stored as float: |F| bottoms out near 1e-7.
      if ((y - deformed.col(p)).norm() > 1e-6 || !near_body(x)) continue;
      // Where the arm's and the torso's blend zones overlap, LBS folds space
      // over itself: a third root between the two with det J < 0. Such an
      // orientation-reversing root is no surface point and is not required.
      skinning.DeformPoint(x.data(), y.data(), &jacobian, nullptr);
      if (jacobian.determinant() <= 0.0) continue;
      bool seen = false;
      for (const Eigen::Vector3d& r : roots) seen |= (r - x).norm() < 1e-4;
      if (!seen) roots.push_back(x);
    }
    two_root_points += roots.size() >= 2 ? 1 : 0;
    bool has_truth = false;
    for (const Eigen::Vector3d& root : roots) {
      has_truth |= (root - truth.col(p)).norm() < 1e-4;
      bool hit = false;
      for (int s = 0; s < found.num_starts(); ++s) {
        hit |= found.valid(p, s) &&
               (found.canonical.col(found.index(p, s)) - root).norm() < 1e-4;
      }
      EXPECT_TRUE(hit) << "point " << p << " root " << root.transpose();
    }
    EXPECT_TRUE(has_truth) << p;
  }
  // The arm covers most of these chest points: they have an arm root too.
  EXPECT_GE(two_root_points, found.num_points / 2);
}

TEST_F(BodySearchTest, RefinesGridRootsOnTheField) {
  const PoseSequence motion = MakeProceduralMotion("reach", 8, 30.0);
  const BoneTransforms<double> bones =
      skeleton_->Bones(motion.poses[5], motion.translations[5]);
  const FieldSkinning exact(*field_, bones);
  const BlendedGridSkinning approximate(*grid_, bones);
  const Eigen::Matrix3Xd truth = SamplePoints(300, 23);
  const Eigen::Matrix3Xd deformed = exact.Deform(truth);
  CorrespondenceOptions options;
  Correspondences found = SearchCorrespondences(approximate, deformed, options);
  // Grid roots are roots of the interpolated field, millimetres off.
  const double before = FoundFraction(found, truth, 1e-4);
  RefineCorrespondences(exact, deformed, 3, options, &found);
  const double after = FoundFraction(found, truth, 1e-4);
  EXPECT_GE(after, 0.99);
  EXPECT_GT(after, before);
  ExpectConsistentFlags(exact, deformed, found, options);
}

TEST(SelectMinimumSdfTest, PicksTheValidCandidateWithTheSmallestSdf) {
  Correspondences found;
  found.num_points = 3;
  found.start_bones = {0, 1, 2};
  found.canonical = Eigen::Matrix3Xd::Zero(3, 9);
  for (int c = 0; c < 9; ++c) found.canonical.col(c).setConstant(c);
  found.residual_norm = Eigen::VectorXd::Zero(9);
  using S = CandidateStatus;
  found.status = {S::kConverged,
                  S::kConverged,
                  S::kDiverged,
                  S::kDiverged,
                  S::kNotConverged,
                  S::kDuplicate,
                  S::kConverged,
                  S::kDiverged,
                  S::kConverged};
  found.iterations.assign(9, 0);
  Eigen::VectorXd sdf(9);
  sdf << 0.3, -0.2, -5.0, -1.0, -1.0, -1.0, 0.1, -9.0, 0.05;
  const CandidateSelection selection = SelectMinimumSdf(found, sdf);
  EXPECT_EQ(selection.start, (std::vector<int>{1, -1, 2}));
  EXPECT_DOUBLE_EQ(selection.sdf[0], -0.2);
  EXPECT_TRUE(std::isinf(selection.sdf[1]));
  EXPECT_DOUBLE_EQ(selection.sdf[2], 0.05);
  EXPECT_EQ(selection.canonical.col(2), Eigen::Vector3d::Constant(8.0));

  // The callback sees only the valid candidates, in one batch.
  int calls = 0;
  const CandidateSelection by_function = SelectMinimumSdf(
      found, [&](const Eigen::Matrix3Xd& points, Eigen::VectorXd* values) {
        ++calls;
        EXPECT_EQ(points.cols(), 4);
        *values = -points.row(0).transpose();  // Larger index, smaller SDF.
      });
  EXPECT_EQ(calls, 1);
  EXPECT_EQ(by_function.start, (std::vector<int>{1, -1, 2}));
  EXPECT_THROW(SelectMinimumSdf(found, Eigen::VectorXd(4)), InputError);
}

TEST(CorrespondenceSearchTest, RejectsBadOptions) {
  const FoldField field(0.1);
  const FieldSkinning skinning(field, FoldBones(1.0));
  const Eigen::Matrix3Xd points = Eigen::Matrix3Xd::Zero(3, 2);
  CorrespondenceOptions options;
  options.start_bones = {0, 24};
  EXPECT_NE(InputErrorMessage([&] {
              SearchCorrespondences(skinning, points, options);
            }).find("start bone 24"),
            std::string::npos);
  options.start_bones.clear();
  EXPECT_THROW(SearchCorrespondences(skinning, points, options), InputError);
  options = CorrespondenceOptions();
  options.converged_tolerance = 2.0;
  EXPECT_THROW(SearchCorrespondences(skinning, points, options), InputError);
}

}  // namespace
}  // namespace pina
