// The rigged glTF 2.0 export of a learned avatar, written with tinygltf.
#include "pina_ceres/fit/gltf_export.h"

#include <glog/logging.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <numeric>
#include <sstream>
#include <vector>

#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/util/file.h"
#include "pina_ceres/util/parallel.h"

namespace pina {
namespace {

// A joint's transform relative to its parent (the root's: to the world).
struct LocalJointTransform {
  Eigen::Quaterniond rotation;
  Eigen::Vector3d translation;
};
using LocalJointTransforms = std::array<LocalJointTransform, kNumJoints>;

// The local transforms whose chain is ComputeBoneTransforms' joint frames:
// [Rodrigues(pose_i) | j_i - j_parent], the root's [R_0 | j_0 + translation].
LocalJointTransforms LocalTransforms(const std::array<int, kNumJoints>& parents,
                                     const RestJoints& rest_joints,
                                     const PoseVector& pose,
                                     const Eigen::Vector3d& translation) {
  LocalJointTransforms local;
  for (int i = 0; i < kNumJoints; ++i) {
    local[i].rotation =
        Eigen::Quaterniond(AxisAngleToRotation(pose.data() + 3 * i));
    const Eigen::Vector3d joint = rest_joints.row(i).transpose();
    local[i].translation =
        parents[i] < 0
            ? Eigen::Vector3d(joint + translation)
            : Eigen::Vector3d(joint - rest_joints.row(parents[i]).transpose());
  }
  return local;
}

// Global 4 x 4 transforms of the chained local ones (parents first).
std::array<Eigen::Matrix4d, kNumJoints> GlobalTransforms(
    const std::array<int, kNumJoints>& parents,
    const LocalJointTransforms& local) {
  std::array<Eigen::Matrix4d, kNumJoints> global;
  for (int i = 0; i < kNumJoints; ++i) {
    Eigen::Matrix4d transform = Eigen::Matrix4d::Identity();
    transform.topLeftCorner<3, 3>() = local[i].rotation.toRotationMatrix();
    transform.topRightCorner<3, 1>() = local[i].translation;
    global[i] = parents[i] < 0 ? transform : global[parents[i]] * transform;
  }
  return global;
}

// The model's single buffer and the views and accessors into it.
class GltfBuilder {
 public:
  explicit GltfBuilder(tinygltf::Model* model) : model_(*model) {
    model_.buffers.resize(1);
  }

  // A new buffer view holding `values` (4-byte aligned) with one accessor of
  // `count` elements of `type` over it; returns the accessor's index.
  template <typename Scalar>
  int AddAccessor(const std::vector<Scalar>& values,
                  int component_type,
                  int type,
                  int target,
                  std::vector<double> min_values = {},
                  std::vector<double> max_values = {}) {
    const int components = tinygltf::GetNumComponentsInType(type);
    CHECK_GT(components, 0);
    CHECK_EQ(values.size() % components, 0u);
    CHECK(!values.empty());
    std::vector<unsigned char>& data = model_.buffers[0].data;
    tinygltf::BufferView view;
    view.buffer = 0;
    view.byteOffset = data.size();
    view.byteLength = values.size() * sizeof(Scalar);
    view.target = target;
    data.resize(view.byteOffset + view.byteLength);
    std::memcpy(data.data() + view.byteOffset, values.data(), view.byteLength);
    data.resize((data.size() + 3) / 4 * 4, 0);
    model_.bufferViews.push_back(view);

    tinygltf::Accessor accessor;
    accessor.bufferView = static_cast<int>(model_.bufferViews.size()) - 1;
    accessor.byteOffset = 0;
    accessor.componentType = component_type;
    accessor.type = type;
    accessor.count = values.size() / components;
    accessor.minValues = std::move(min_values);
    accessor.maxValues = std::move(max_values);
    model_.accessors.push_back(accessor);
    return static_cast<int>(model_.accessors.size()) - 1;
  }

  // Float values with their per-component min and max (glTF requires them
  // for POSITION and animation inputs), taken from the stored floats.
  int AddFloatAccessorWithBounds(const std::vector<float>& values,
                                 int type,
                                 int target) {
    const int components = tinygltf::GetNumComponentsInType(type);
    std::vector<double> min_values(components,
                                   std::numeric_limits<double>::infinity());
    std::vector<double> max_values(components,
                                   -std::numeric_limits<double>::infinity());
    for (size_t n = 0; n < values.size(); ++n) {
      const int c = static_cast<int>(n % components);
      min_values[c] = std::min<double>(min_values[c], values[n]);
      max_values[c] = std::max<double>(max_values[c], values[n]);
    }
    return AddAccessor(values,
                       TINYGLTF_COMPONENT_TYPE_FLOAT,
                       type,
                       target,
                       std::move(min_values),
                       std::move(max_values));
  }

 private:
  tinygltf::Model& model_;
};

void AppendVector(const Eigen::Vector3d& vector, std::vector<float>* values) {
  for (int a = 0; a < 3; ++a) values->push_back(static_cast<float>(vector[a]));
}

// x, y, z, w: glTF's quaternion order.
void AppendQuaternion(const Eigen::Quaterniond& quaternion,
                      std::vector<float>* values) {
  for (const double value :
       {quaternion.x(), quaternion.y(), quaternion.z(), quaternion.w()}) {
    values->push_back(static_cast<float>(value));
  }
}

// The skinning network's 24 weights at the canonical vertices (24 x V).
Eigen::MatrixXd VertexSkinningWeights(const Avatar& avatar,
                                      const TriangleMesh& canonical) {
  const SkinningNetwork network(avatar.skinning_options);
  CHECK_EQ(static_cast<int>(avatar.skinning_parameters.size()),
           network.num_parameters());
  const NetworkSkinningField field(network, avatar.skinning_parameters.data());
  const int num_vertices = canonical.num_vertices();
  Eigen::Matrix3Xd points(3, num_vertices);
  for (int v = 0; v < num_vertices; ++v) points.col(v) = canonical.vertices[v];
  Eigen::MatrixXd weights(kNumJoints, num_vertices);
  constexpr int kChunk = 4096;
  const int num_chunks = (num_vertices + kChunk - 1) / kChunk;
  ParallelFor(0, num_chunks, [&](int64_t chunk) {
    const int begin = static_cast<int>(chunk) * kChunk;
    const int count = std::min(kChunk, num_vertices - begin);
    Eigen::MatrixXd chunk_weights;
    field.Evaluate(points.middleCols(begin, count), &chunk_weights, nullptr);
    weights.middleCols(begin, count) = chunk_weights;
  });
  return weights;
}

// glTF's COLOR_0 is linear; the avatar's colours are the images' (sRGB)
// values in [0, 1].
float SrgbToLinear(float c) {
  return c <= 0.04045f ? c / 12.92f : std::pow((c + 0.055f) / 1.055f, 2.4f);
}

// The mesh primitive: positions, normals, joints, weights and indices, and
// COLOR_0 when the mesh has vertex colours.
tinygltf::Primitive MeshPrimitive(const Avatar& avatar,
                                  const TriangleMesh& canonical,
                                  GltfBuilder* builder) {
  TriangleMesh mesh = canonical;
  if (static_cast<int>(mesh.vertex_normals.size()) != mesh.num_vertices()) {
    mesh.ComputeVertexNormals();
  }
  const Eigen::MatrixXd weights = VertexSkinningWeights(avatar, mesh);
  const bool colored =
      static_cast<int>(mesh.vertex_colors.size()) == mesh.num_vertices();
  std::vector<float> positions, normals, vertex_weights, colors;
  std::vector<uint8_t> vertex_joints;
  for (int v = 0; v < mesh.num_vertices(); ++v) {
    AppendVector(mesh.vertices[v], &positions);
    const Eigen::Vector3d& normal = mesh.vertex_normals[v];
    // glTF normals must be unit vectors; a vertex of degenerate faces only
    // has none.
    AppendVector(normal.norm() > 1e-12 ? Eigen::Vector3d(normal.normalized())
                                       : Eigen::Vector3d::UnitY(),
                 &normals);
    if (colored) {
      for (int c = 0; c < 3; ++c) {
        colors.push_back(
            SrgbToLinear(std::clamp(mesh.vertex_colors[v][c], 0.0f, 1.0f)));
      }
    }
    const VertexInfluences influences = LargestInfluences(weights.col(v));
    for (int k = 0; k < kGltfInfluences; ++k) {
      vertex_joints.push_back(static_cast<uint8_t>(influences.joints[k]));
      vertex_weights.push_back(static_cast<float>(influences.weights[k]));
    }
  }
  std::vector<uint32_t> indices;
  for (const Eigen::Vector3i& face : mesh.faces) {
    for (int c = 0; c < 3; ++c) indices.push_back(face[c]);
  }
  tinygltf::Primitive primitive;
  primitive.mode = TINYGLTF_MODE_TRIANGLES;
  primitive.attributes["POSITION"] = builder->AddFloatAccessorWithBounds(
      positions, TINYGLTF_TYPE_VEC3, TINYGLTF_TARGET_ARRAY_BUFFER);
  primitive.attributes["NORMAL"] =
      builder->AddAccessor(normals,
                           TINYGLTF_COMPONENT_TYPE_FLOAT,
                           TINYGLTF_TYPE_VEC3,
                           TINYGLTF_TARGET_ARRAY_BUFFER);
  primitive.attributes["JOINTS_0"] =
      builder->AddAccessor(vertex_joints,
                           TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE,
                           TINYGLTF_TYPE_VEC4,
                           TINYGLTF_TARGET_ARRAY_BUFFER);
  primitive.attributes["WEIGHTS_0"] =
      builder->AddAccessor(vertex_weights,
                           TINYGLTF_COMPONENT_TYPE_FLOAT,
                           TINYGLTF_TYPE_VEC4,
                           TINYGLTF_TARGET_ARRAY_BUFFER);
  if (colored) {
    primitive.attributes["COLOR_0"] =
        builder->AddAccessor(colors,
                             TINYGLTF_COMPONENT_TYPE_FLOAT,
                             TINYGLTF_TYPE_VEC3,
                             TINYGLTF_TARGET_ARRAY_BUFFER);
  }
  primitive.indices =
      builder->AddAccessor(indices,
                           TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT,
                           TINYGLTF_TYPE_SCALAR,
                           TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  return primitive;
}

// Rotation channels of every joint and the root's translation channel, one
// LINEAR keyframe per frame (the frames' times share one input accessor).
tinygltf::Animation MotionAnimation(const std::array<int, kNumJoints>& parents,
                                    const RestJoints& rest_joints,
                                    const PoseSequence& motion,
                                    const GltfExportOptions& options,
                                    GltfBuilder* builder) {
  CHECK_GT(motion.num_frames(), 0);
  CHECK_EQ(motion.translations.size(), motion.poses.size());
  CHECK_GT(options.frames_per_second, 0.0);
  std::vector<float> times;
  std::array<std::vector<float>, kNumJoints> rotations;
  std::vector<float> root_translations;
  std::array<Eigen::Quaterniond, kNumJoints> previous;
  for (int frame = 0; frame < motion.num_frames(); ++frame) {
    times.push_back(static_cast<float>(frame / options.frames_per_second));
    const LocalJointTransforms local = LocalTransforms(
        parents, rest_joints, motion.poses[frame], motion.translations[frame]);
    for (int i = 0; i < kNumJoints; ++i) {
      Eigen::Quaterniond rotation = local[i].rotation;
      // q and -q are the same rotation; keep consecutive keyframes in the
      // same hemisphere so that interpolation takes the short way.
      if (frame > 0 && previous[i].dot(rotation) < 0.0) {
        rotation.coeffs() = -rotation.coeffs();
      }
      previous[i] = rotation;
      AppendQuaternion(rotation, &rotations[i]);
    }
    AppendVector(local[0].translation, &root_translations);
  }
  tinygltf::Animation animation;
  animation.name = options.animation_name;
  const int input = builder->AddFloatAccessorWithBounds(
      times, TINYGLTF_TYPE_SCALAR, /*target=*/0);
  const auto add_channel = [&](int node, const char* path, int output) {
    tinygltf::AnimationSampler sampler;
    sampler.input = input;
    sampler.output = output;
    sampler.interpolation = "LINEAR";
    animation.samplers.push_back(sampler);
    tinygltf::AnimationChannel channel;
    channel.sampler = static_cast<int>(animation.samplers.size()) - 1;
    channel.target_node = node;
    channel.target_path = path;
    animation.channels.push_back(channel);
  };
  for (int i = 0; i < kNumJoints; ++i) {
    add_channel(i,
                "rotation",
                builder->AddAccessor(rotations[i],
                                     TINYGLTF_COMPONENT_TYPE_FLOAT,
                                     TINYGLTF_TYPE_VEC4,
                                     /*target=*/0));
  }
  add_channel(0,
              "translation",
              builder->AddAccessor(root_translations,
                                   TINYGLTF_COMPONENT_TYPE_FLOAT,
                                   TINYGLTF_TYPE_VEC3,
                                   /*target=*/0));
  return animation;
}

}  // namespace

VertexInfluences LargestInfluences(
    const Eigen::Ref<const Eigen::VectorXd>& weights) {
  CHECK_EQ(weights.size(), kNumJoints);
  std::array<int, kNumJoints> order;
  std::iota(order.begin(), order.end(), 0);
  std::stable_sort(order.begin(), order.end(), [&](int a, int b) {
    return weights[a] > weights[b];
  });
  VertexInfluences influences;
  double sum = 0.0;
  for (int k = 0; k < kGltfInfluences; ++k) {
    CHECK_GE(weights[order[k]], 0.0);
    influences.joints[k] = order[k];
    influences.weights[k] = weights[order[k]];
    sum += influences.weights[k];
  }
  CHECK_GT(sum, 0.0);
  for (double& weight : influences.weights) weight /= sum;
  return influences;
}

std::string RiggedGltfBinary(const Avatar& avatar,
                             const BodyModel& body,
                             const TriangleMesh& canonical,
                             const PoseSequence* motion,
                             const GltfExportOptions& options) {
  CHECK_GT(canonical.num_faces(), 0);
  CHECK_EQ(avatar.skinning_options.num_bones, kNumJoints);
  const BodyPoser poser(body, avatar.betas);
  const std::array<int, kNumJoints>& parents = body.parents;
  const RestJoints& rest_joints = poser.rest_joints();

  tinygltf::Model model;
  model.asset.version = "2.0";
  model.asset.generator = "pina_ceres (pina_export)";
  GltfBuilder builder(&model);

  // Nodes 0..23: the joints in the bind (canonical) pose; node 24: the mesh.
  const LocalJointTransforms bind = LocalTransforms(
      parents, rest_joints, avatar.canonical_pose, Eigen::Vector3d::Zero());
  model.nodes.resize(kNumJoints + 1);
  for (int i = 0; i < kNumJoints; ++i) {
    tinygltf::Node& node = model.nodes[i];
    node.name = kJointNames[i];
    const Eigen::Quaterniond& rotation = bind[i].rotation;
    node.rotation = {rotation.x(), rotation.y(), rotation.z(), rotation.w()};
    node.translation = {bind[i].translation.x(),
                        bind[i].translation.y(),
                        bind[i].translation.z()};
    if (parents[i] >= 0) model.nodes[parents[i]].children.push_back(i);
  }
  const std::array<Eigen::Matrix4d, kNumJoints> bind_globals =
      GlobalTransforms(parents, bind);
  std::vector<float> inverse_bind_matrices;
  for (int i = 0; i < kNumJoints; ++i) {
    const Eigen::Matrix4d inverse = bind_globals[i].inverse();
    // Column-major, as glTF stores matrices.
    for (int e = 0; e < 16; ++e) {
      inverse_bind_matrices.push_back(static_cast<float>(inverse.data()[e]));
    }
  }
  tinygltf::Skin skin;
  skin.name = "skeleton";
  skin.skeleton = 0;
  skin.joints.resize(kNumJoints);
  std::iota(skin.joints.begin(), skin.joints.end(), 0);
  skin.inverseBindMatrices = builder.AddAccessor(inverse_bind_matrices,
                                                 TINYGLTF_COMPONENT_TYPE_FLOAT,
                                                 TINYGLTF_TYPE_MAT4,
                                                 /*target=*/0);
  model.skins.push_back(skin);

  // glTF's default material is fully metallic, which PBR viewers without an
  // environment map render black (three.js does): a matte grey instead.
  tinygltf::Material material;
  material.name = "avatar";
  // COLOR_0 multiplies the base colour: white when the mesh is coloured.
  const double base =
      canonical.vertex_colors.size() == canonical.vertices.size() ? 1.0 : 0.8;
  material.pbrMetallicRoughness.baseColorFactor = {base, base, base, 1.0};
  material.pbrMetallicRoughness.metallicFactor = 0.0;
  material.pbrMetallicRoughness.roughnessFactor = 0.8;
  material.doubleSided = false;
  model.materials.push_back(material);

  tinygltf::Mesh mesh;
  mesh.name = "avatar";
  mesh.primitives.push_back(MeshPrimitive(avatar, canonical, &builder));
  mesh.primitives.back().material = 0;
  model.meshes.push_back(mesh);
  tinygltf::Node& mesh_node = model.nodes[kNumJoints];
  mesh_node.name = "avatar";
  mesh_node.mesh = 0;
  mesh_node.skin = 0;

  if (motion != nullptr) {
    model.animations.push_back(
        MotionAnimation(parents, rest_joints, *motion, options, &builder));
  }

  tinygltf::Scene scene;
  scene.name = "avatar";
  scene.nodes = {kNumJoints, 0};  // The skinned mesh and the skeleton's root.
  model.scenes.push_back(scene);
  model.defaultScene = 0;

  std::ostringstream stream;
  tinygltf::TinyGLTF writer;
  CHECK(writer.WriteGltfSceneToStream(
      &model, stream, /*prettyPrint=*/false, /*writeBinary=*/true));
  return stream.str();
}

void WriteRiggedGltf(const std::string& path,
                     const Avatar& avatar,
                     const BodyModel& body,
                     const TriangleMesh& canonical,
                     const PoseSequence* motion,
                     const GltfExportOptions& options) {
  WriteStringAtomically(
      path, RiggedGltfBinary(avatar, body, canonical, motion, options));
}

}  // namespace pina
