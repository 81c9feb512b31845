// BodyModel validation, SMPL-layout .npz input/output, shaping and posing in
// double.
#include "pina_ceres/body/body_model.h"

#include <cmath>
#include <string>
#include <utility>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/io/npz.h"
#include "pina_ceres/util/error.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

using RowMajorMatrixXd =
    Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>;

// SMPL stores the root's parent in kintree_table as uint32 -1.
constexpr double kUint32RootParent = 4294967295.0;

std::string ShapeOf(const Eigen::MatrixXd& matrix) {
  return StrCat("(", matrix.rows(), ", ", matrix.cols(), ")");
}

void RequireFinite(const Eigen::MatrixXd& matrix,
                   const std::string& source,
                   const char* name) {
  if (matrix.allFinite()) return;
  for (Eigen::Index r = 0; r < matrix.rows(); ++r) {
    for (Eigen::Index c = 0; c < matrix.cols(); ++c) {
      PINA_INPUT_CHECK(std::isfinite(matrix(r, c)),
                       source,
                       ": array '",
                       name,
                       "' has a non-finite value (",
                       matrix(r, c),
                       ") at row ",
                       r,
                       ", column ",
                       c);
    }
  }
}

// The C-order values of `array` as a (rows, cols) matrix.
Eigen::MatrixXd ToMatrix(const NpyArray& array,
                         Eigen::Index rows,
                         Eigen::Index cols) {
  CHECK_EQ(static_cast<Eigen::Index>(array.values.size()), rows * cols);
  return Eigen::Map<const RowMajorMatrixXd>(array.values.data(), rows, cols);
}

NpyArray ToArray(const Eigen::MatrixXd& matrix,
                 const std::vector<int64_t>& shape) {
  NpyArray array;
  array.dtype = "<f8";
  array.shape = shape;
  const RowMajorMatrixXd row_major = matrix;
  array.values.assign(row_major.data(), row_major.data() + row_major.size());
  CHECK_EQ(static_cast<int64_t>(array.values.size()), array.size());
  return array;
}

int ToIndex(double value,
            const std::string& path,
            const char* name,
            int64_t i) {
  PINA_INPUT_CHECK(std::isfinite(value) && value == std::floor(value) &&
                       value >= -1.0 && value <= 2147483647.0,
                   path,
                   ": array '",
                   name,
                   "' has a non-integer or out-of-range value ",
                   value,
                   " at index ",
                   i);
  return static_cast<int>(value);
}

}  // namespace

void BodyModel::Validate() const {
  const Eigen::Index num_vertices = v_template.rows();
  PINA_INPUT_CHECK(num_vertices > 0 && v_template.cols() == 3,
                   source,
                   ": array 'v_template' has shape ",
                   ShapeOf(v_template),
                   " but expected (V, 3) with V > 0");
  PINA_INPUT_CHECK(
      shapedirs.rows() == 3 * num_vertices || shapedirs.size() == 0,
      source,
      ": array 'shapedirs' has ",
      shapedirs.rows(),
      " rows but expected 3 V = ",
      3 * num_vertices);
  PINA_INPUT_CHECK(
      posedirs.size() == 0 || (posedirs.rows() == 3 * num_vertices &&
                               posedirs.cols() == kNumPoseFeatures),
      source,
      ": array 'posedirs' has shape ",
      ShapeOf(posedirs),
      " but expected (3 V, 207) = (",
      3 * num_vertices,
      ", 207) or none");
  PINA_INPUT_CHECK(
      j_regressor.rows() == kNumJoints && j_regressor.cols() == num_vertices,
      source,
      ": array 'J_regressor' has shape ",
      ShapeOf(j_regressor),
      " but expected (24, V) = (24, ",
      num_vertices,
      ")");
  PINA_INPUT_CHECK(skinning_weights.rows() == num_vertices &&
                       skinning_weights.cols() == kNumJoints,
                   source,
                   ": array 'weights' has shape ",
                   ShapeOf(skinning_weights),
                   " but expected (V, 24) = (",
                   num_vertices,
                   ", 24)");
  RequireFinite(v_template, source, "v_template");
  RequireFinite(shapedirs, source, "shapedirs");
  RequireFinite(posedirs, source, "posedirs");
  RequireFinite(j_regressor, source, "J_regressor");
  RequireFinite(skinning_weights, source, "weights");
  for (Eigen::Index v = 0; v < num_vertices; ++v) {
    const double sum = skinning_weights.row(v).sum();
    PINA_INPUT_CHECK(std::abs(sum - 1.0) <= 1e-3,
                     source,
                     ": skinning weights ('weights') of vertex ",
                     v,
                     " sum to ",
                     sum,
                     " but must sum to 1 (within 1e-3)");
  }
  PINA_INPUT_CHECK(parents[0] == -1,
                   source,
                   ": kintree_table: joint 0 (",
                   kJointNames[0],
                   ") must be the root (parent -1), but its parent is ",
                   parents[0]);
  for (int i = 1; i < kNumJoints; ++i) {
    PINA_INPUT_CHECK(parents[i] >= 0 && parents[i] < i,
                     source,
                     ": kintree_table: joint ",
                     i,
                     " (",
                     kJointNames[i],
                     ") has parent ",
                     parents[i],
                     " but parents must be joints with a smaller index");
  }
  PINA_INPUT_CHECK(faces.rows() == 0 || faces.cols() == 3,
                   source,
                   ": array 'f' has ",
                   faces.cols(),
                   " columns but expected (F, 3)");
  for (Eigen::Index f = 0; f < faces.rows(); ++f) {
    for (int k = 0; k < faces.cols(); ++k) {
      PINA_INPUT_CHECK(faces(f, k) >= 0 && faces(f, k) < num_vertices,
                       source,
                       ": array 'f': face ",
                       f,
                       " has vertex index ",
                       faces(f, k),
                       " outside [0, V) = [0, ",
                       num_vertices,
                       ")");
    }
  }
}

BodyModel ReadBodyModel(const std::string& path) {
  // Only these arrays are parsed: SMPL files converted from .pkl often carry
  // extra ones (strings such as 'bs_style') that are irrelevant here.
  const NpzArchive arrays = ReadNpz(path,
                                    {"v_template",
                                     "shapedirs",
                                     "posedirs",
                                     "J_regressor",
                                     "weights",
                                     "kintree_table",
                                     "f"});
  BodyModel model;
  model.source = path;

  const NpyArray& v_template =
      RequireArray(arrays, path, "v_template", {-1, 3}, "(V, 3)");
  const int64_t num_vertices = v_template.shape[0];
  PINA_INPUT_CHECK(
      num_vertices > 0, path, ": array 'v_template' has no vertices");
  model.v_template = ToMatrix(v_template, num_vertices, 3);

  const NpyArray& shapedirs = RequireArray(
      arrays, path, "shapedirs", {num_vertices, 3, -1}, "(V, 3, B)");
  // (V, 3, B) in C order is the (3V, B) matrix with row 3 v + axis.
  model.shapedirs = ToMatrix(shapedirs, 3 * num_vertices, shapedirs.shape[2]);

  if (arrays.count("posedirs") > 0) {
    const NpyArray& posedirs = RequireArray(arrays,
                                            path,
                                            "posedirs",
                                            {num_vertices, 3, kNumPoseFeatures},
                                            "(V, 3, 207)");
    model.posedirs = ToMatrix(posedirs, 3 * num_vertices, kNumPoseFeatures);
  }

  model.j_regressor = ToMatrix(
      RequireArray(
          arrays, path, "J_regressor", {kNumJoints, num_vertices}, "(24, V)"),
      kNumJoints,
      num_vertices);
  model.skinning_weights = ToMatrix(
      RequireArray(
          arrays, path, "weights", {num_vertices, kNumJoints}, "(V, 24)"),
      num_vertices,
      kNumJoints);

  // Row 0: parent of the joint in row 1 (SMPL has row 1 = 0..23, but honour any
  // order).
  const NpyArray& kintree =
      RequireArray(arrays, path, "kintree_table", {2, kNumJoints}, "(2, 24)");
  std::array<bool, kNumJoints> seen{};
  for (int i = 0; i < kNumJoints; ++i) {
    const int joint =
        ToIndex(kintree.values[kNumJoints + i], path, "kintree_table", i);
    PINA_INPUT_CHECK(
        joint >= 0 && joint < kNumJoints && !seen[joint],
        path,
        ": array 'kintree_table': row 1 must list joints 0..23 once each, got ",
        joint,
        " at column ",
        i);
    seen[joint] = true;
    const double parent = kintree.values[i];
    model.parents[joint] = parent == kUint32RootParent
                               ? -1
                               : ToIndex(parent, path, "kintree_table", i);
  }

  const NpyArray& faces = RequireArray(arrays, path, "f", {-1, 3}, "(F, 3)");
  model.faces.resize(faces.shape[0], 3);
  for (int64_t i = 0; i < faces.size(); ++i) {
    model.faces(i / 3, i % 3) = ToIndex(faces.values[i], path, "f", i);
  }

  model.Validate();
  return model;
}

void WriteBodyModel(const std::string& path, const BodyModel& model) {
  model.Validate();
  const int64_t num_vertices = model.num_vertices();
  NpzArchive arrays;
  arrays["v_template"] = ToArray(model.v_template, {num_vertices, 3});
  if (model.shapedirs.size() > 0) {
    arrays["shapedirs"] =
        ToArray(model.shapedirs, {num_vertices, 3, model.shapedirs.cols()});
  } else {
    arrays["shapedirs"] =
        ToArray(Eigen::MatrixXd(3 * num_vertices, 0), {num_vertices, 3, 0});
  }
  if (model.has_pose_blend_shapes()) {
    arrays["posedirs"] =
        ToArray(model.posedirs, {num_vertices, 3, kNumPoseFeatures});
  }
  arrays["J_regressor"] =
      ToArray(model.j_regressor, {kNumJoints, num_vertices});
  arrays["weights"] =
      ToArray(model.skinning_weights, {num_vertices, kNumJoints});

  NpyArray& kintree = arrays["kintree_table"];
  kintree.dtype = "<i8";
  kintree.shape = {2, kNumJoints};
  for (int i = 0; i < kNumJoints; ++i)
    kintree.values.push_back(model.parents[i]);
  for (int i = 0; i < kNumJoints; ++i) kintree.values.push_back(i);

  NpyArray& faces = arrays["f"];
  faces.dtype = "<i8";
  faces.shape = {model.faces.rows(), 3};
  for (Eigen::Index f = 0; f < model.faces.rows(); ++f) {
    for (int k = 0; k < 3; ++k) faces.values.push_back(model.faces(f, k));
  }
  WriteNpz(path, arrays);
}

BodyModel LoadBodyModelOrDefault(const std::string& path) {
  if (path.empty()) return MakeDefaultBody();
  return ReadBodyModel(path);
}

Eigen::MatrixXd ShapedVertices(const BodyModel& model,
                               const Eigen::VectorXd& betas) {
  const int num_vertices = model.num_vertices();
  PINA_INPUT_CHECK(betas.size() <= model.num_betas(),
                   "betas have ",
                   betas.size(),
                   " values but the body model '",
                   model.source,
                   "' has only ",
                   model.num_betas(),
                   " shape coefficients");
  PINA_INPUT_CHECK(betas.allFinite(), "betas contain a non-finite value");
  Eigen::MatrixXd shaped = model.v_template;
  if (betas.size() == 0) return shaped;
  const Eigen::VectorXd offsets =
      model.shapedirs.leftCols(betas.size()) * betas;
  shaped += Eigen::Map<const RowMajorMatrixXd>(offsets.data(), num_vertices, 3);
  return shaped;
}

RestJoints ComputeRestJoints(const BodyModel& model,
                             const Eigen::VectorXd& betas) {
  return model.j_regressor * ShapedVertices(model, betas);
}

BodyPoser::BodyPoser(const BodyModel& model, const Eigen::VectorXd& betas)
    : model_(model), shaped_vertices_(ShapedVertices(model, betas)) {
  CHECK_EQ(model.j_regressor.rows(), kNumJoints);
  CHECK_EQ(model.j_regressor.cols(), model.num_vertices());
  CHECK_EQ(model.skinning_weights.rows(), model.num_vertices());
  CHECK_EQ(model.skinning_weights.cols(), kNumJoints);
  rest_joints_ = model.j_regressor * shaped_vertices_;
}

Eigen::MatrixXd BodyPoser::PoseVertices(
    const PoseVector& pose,
    const Eigen::Vector3d& translation,
    BoneTransforms<double>* bone_transforms) const {
  BoneTransforms<double> transforms;
  ComputeBoneTransforms(model_.parents,
                        rest_joints_,
                        pose.data(),
                        translation.data(),
                        &transforms);
  // Pose blend shapes for all vertices at once (one matrix-vector product),
  // then skin.
  Eigen::MatrixXd rest = shaped_vertices_;
  if (model_.has_pose_blend_shapes()) {
    const Eigen::VectorXd offsets =
        model_.posedirs * ComputePoseFeature(pose.data());
    rest += Eigen::Map<const RowMajorMatrixXd>(offsets.data(), rest.rows(), 3);
  }
  Eigen::MatrixXd posed(rest.rows(), 3);
  ParallelFor(0, rest.rows(), [&](int64_t v) {
    Eigen::Matrix<double, 3, 4> blended = Eigen::Matrix<double, 3, 4>::Zero();
    for (int joint = 0; joint < kNumJoints; ++joint) {
      const double weight = model_.skinning_weights(v, joint);
      if (weight != 0.0) blended += weight * transforms[joint];
    }
    const Eigen::Vector3d x = rest.row(v).transpose();
    posed.row(v) = (blended.leftCols<3>() * x + blended.col(3)).transpose();
  });
  if (bone_transforms != nullptr) *bone_transforms = transforms;
  return posed;
}

TriangleMesh BodyPoser::PosedMesh(const PoseVector& pose,
                                  const Eigen::Vector3d& translation) const {
  const Eigen::MatrixXd posed = PoseVertices(pose, translation);
  std::vector<Eigen::Vector3d> vertices;
  vertices.reserve(posed.rows());
  for (Eigen::Index v = 0; v < posed.rows(); ++v) {
    vertices.push_back(posed.row(v));
  }
  return BodyMesh(model_, std::move(vertices));
}

TriangleMesh BodyMesh(const BodyModel& body,
                      std::vector<Eigen::Vector3d> vertices) {
  TriangleMesh mesh;
  mesh.vertices = std::move(vertices);
  mesh.faces.reserve(body.faces.rows());
  for (Eigen::Index f = 0; f < body.faces.rows(); ++f) {
    mesh.faces.push_back(body.faces.row(f).transpose());
  }
  return mesh;
}

}  // namespace pina
