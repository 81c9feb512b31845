// The rigged glTF export read back with tinygltf: the skeleton and skin match
// the body model and the canonical joints, glTF's skinning of the file at a
// frame of its animation equals the library's forward skinning with the same
// 4 weights, and the file keeps the spec's structural rules that matter here
// (the Khronos glTF-Validator is not available on Debian 12, so the rules are
// checked here: ExpectStructurallyValid).
#include "pina_ceres/fit/gltf_export.h"

#include <gtest/gtest.h>
#include <tiny_gltf.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <map>
#include <set>
#include <utility>
#include <vector>

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/deform/canonical_skeleton.h"
#include "pina_ceres/deform/forward_skinning.h"
#include "pina_ceres/deform/network_skinning_field.h"
#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/pretrain.h"

namespace pina {
namespace {

constexpr int kMotionFrames = 5;

// A small avatar with a non-trivial shape (betas) and canonical pose (the
// Da-pose with a turned root and a bent spine), untrained networks, and the
// canonical body's mesh as its canonical mesh (vertices on every part).
struct Scene {
  BodyModel body = MakeDefaultBody();
  Avatar avatar;
  TriangleMesh canonical;
  PoseSequence motion = MakeProceduralMotion("reach", kMotionFrames, 90.0);
  std::string glb;
  tinygltf::Model model;
  std::string load_error, load_warning;
  bool loaded = false;

  Scene() {
    avatar.shape_options.hidden_widths = {16};
    avatar.shape_options.skip_layers = {};
    avatar.shape_options.num_frequencies = 1;
    avatar.skinning_options.hidden_widths = {16};
    avatar.shape_parameters.resize(
        ShapeNetwork(avatar.shape_options).num_parameters());
    const SkinningNetwork skinning(avatar.skinning_options);
    avatar.skinning_parameters.resize(skinning.num_parameters());
    skinning.Initialize(3, avatar.skinning_parameters.data());
    avatar.betas = Eigen::VectorXd::LinSpaced(body.num_betas(), -1.0, 1.0);
    avatar.canonical_pose[1] = 0.4;  // Root about y.
    avatar.canonical_pose[9] = 0.2;  // spine1 about x.
    avatar.canonical_pose[11] = -0.3;
    canonical = CanonicalBodyMesh(body, avatar.betas, avatar.canonical_pose);
    GltfExportOptions options;
    options.animation_name = "reach";
    glb = RiggedGltfBinary(avatar, body, canonical, &motion, options);
    tinygltf::TinyGLTF loader;
    loaded = loader.LoadBinaryFromMemory(
        &model,
        &load_error,
        &load_warning,
        reinterpret_cast<const unsigned char*>(glb.data()),
        static_cast<unsigned int>(glb.size()));
  }
};

const Scene& GetScene() {
  static const Scene scene;
  return scene;
}

// An accessor's values as doubles, `components` per element (tightly packed
// views: the exporter writes no byteStride).
std::vector<double> AccessorValues(const tinygltf::Model& model,
                                   int accessor_index) {
  const tinygltf::Accessor& accessor = model.accessors.at(accessor_index);
  const tinygltf::BufferView& view = model.bufferViews.at(accessor.bufferView);
  EXPECT_EQ(view.byteStride, 0u);
  const unsigned char* data = model.buffers.at(view.buffer).data.data() +
                              view.byteOffset + accessor.byteOffset;
  const size_t num_values =
      accessor.count * tinygltf::GetNumComponentsInType(accessor.type);
  std::vector<double> values(num_values);
  for (size_t n = 0; n < num_values; ++n) {
    switch (accessor.componentType) {
      case TINYGLTF_COMPONENT_TYPE_FLOAT: {
        float value;
        std::memcpy(&value, data + 4 * n, 4);
        values[n] = value;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_INT: {
        uint32_t value;
        std::memcpy(&value, data + 4 * n, 4);
        values[n] = value;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT: {
        uint16_t value;
        std::memcpy(&value, data + 2 * n, 2);
        values[n] = value;
        break;
      }
      case TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE:
        values[n] = data[n];
        break;
      default:
        ADD_FAILURE() << "unexpected component type " << accessor.componentType;
    }
  }
  return values;
}

const tinygltf::Primitive& AvatarPrimitive(const tinygltf::Model& model) {
  return model.meshes.at(0).primitives.at(0);
}

std::vector<double> AttributeValues(const tinygltf::Model& model,
                                    const std::string& attribute) {
  return AccessorValues(model, AvatarPrimitive(model).attributes.at(attribute));
}

// Column-major 4 x 4 matrices of the skin's inverse bind matrices.
std::vector<Eigen::Matrix4d> InverseBindMatrices(const tinygltf::Model& model) {
  const std::vector<double> values =
      AccessorValues(model, model.skins.at(0).inverseBindMatrices);
  std::vector<Eigen::Matrix4d> matrices(values.size() / 16);
  for (size_t m = 0; m < matrices.size(); ++m) {
    matrices[m] = Eigen::Map<const Eigen::Matrix4d>(values.data() + 16 * m);
  }
  return matrices;
}

// Each node's parent (-1 for roots).
std::vector<int> NodeParents(const tinygltf::Model& model) {
  std::vector<int> parents(model.nodes.size(), -1);
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    for (const int child : model.nodes[n].children) {
      EXPECT_EQ(parents.at(child), -1) << "node " << child << " has 2 parents";
      parents.at(child) = static_cast<int>(n);
    }
  }
  return parents;
}

Eigen::Matrix4d NodeLocalMatrix(const std::vector<double>& rotation_xyzw,
                                const std::vector<double>& translation) {
  Eigen::Matrix4d local = Eigen::Matrix4d::Identity();
  if (!rotation_xyzw.empty()) {
    const Eigen::Quaterniond rotation(
        rotation_xyzw[3], rotation_xyzw[0], rotation_xyzw[1], rotation_xyzw[2]);
    local.topLeftCorner<3, 3>() = rotation.normalized().toRotationMatrix();
  }
  if (!translation.empty()) {
    local.topRightCorner<3, 1>() =
        Eigen::Vector3d(translation[0], translation[1], translation[2]);
  }
  return local;
}

// The skin's joint matrices (glTF: global transform of the joint node times
// its inverse bind matrix) with the nodes' TRS replaced by the animation's
// keyframe `frame` where a channel targets them (frame < 0: the nodes' own).
std::vector<Eigen::Matrix4d> JointMatrices(const tinygltf::Model& model,
                                           int frame) {
  const size_t num_nodes = model.nodes.size();
  std::vector<std::vector<double>> rotations(num_nodes),
      translations(num_nodes);
  for (size_t n = 0; n < num_nodes; ++n) {
    EXPECT_TRUE(model.nodes[n].matrix.empty());
    EXPECT_TRUE(model.nodes[n].scale.empty());
    rotations[n] = model.nodes[n].rotation;
    translations[n] = model.nodes[n].translation;
  }
  if (frame >= 0) {
    const tinygltf::Animation& animation = model.animations.at(0);
    for (const tinygltf::AnimationChannel& channel : animation.channels) {
      const tinygltf::AnimationSampler& sampler =
          animation.samplers.at(channel.sampler);
      const std::vector<double> output = AccessorValues(model, sampler.output);
      const int width = channel.target_path == "rotation" ? 4 : 3;
      const std::vector<double> keyframe(output.begin() + width * frame,
                                         output.begin() + width * (frame + 1));
      if (channel.target_path == "rotation") {
        rotations.at(channel.target_node) = keyframe;
      } else {
        translations.at(channel.target_node) = keyframe;
      }
    }
  }
  const std::vector<int> parents = NodeParents(model);
  std::vector<Eigen::Matrix4d> globals(num_nodes);
  std::vector<bool> done(num_nodes, false);
  // Parents first (the hierarchy is a forest; repeat until all are done).
  for (size_t pass = 0; pass < num_nodes; ++pass) {
    for (size_t n = 0; n < num_nodes; ++n) {
      if (done[n] || (parents[n] >= 0 && !done[parents[n]])) continue;
      const Eigen::Matrix4d local =
          NodeLocalMatrix(rotations[n], translations[n]);
      globals[n] = parents[n] < 0 ? local : globals[parents[n]] * local;
      done[n] = true;
    }
  }
  const std::vector<Eigen::Matrix4d> inverse_binds = InverseBindMatrices(model);
  const tinygltf::Skin& skin = model.skins.at(0);
  std::vector<Eigen::Matrix4d> joint_matrices(skin.joints.size());
  for (size_t j = 0; j < skin.joints.size(); ++j) {
    joint_matrices[j] = globals.at(skin.joints[j]) * inverse_binds.at(j);
  }
  return joint_matrices;
}

// The skinning network with each point's weights cut to LargestInfluences
// (the other 20 zero): the library's forward skinning of it is the LBS glTF
// viewers apply to the exported weights.
class LargestInfluencesField : public SkinningField {
 public:
  explicit LargestInfluencesField(const SkinningField& field) : field_(field) {}

  void Evaluate(const Eigen::Ref<const Eigen::Matrix3Xd>& points,
                Eigen::MatrixXd* weights,
                Eigen::MatrixXd* gradients) const override {
    CHECK(gradients == nullptr);
    const Eigen::MatrixXd full = field_.Weights(points);
    weights->setZero(kNumJoints, points.cols());
    for (Eigen::Index p = 0; p < points.cols(); ++p) {
      const VertexInfluences influences = LargestInfluences(full.col(p));
      for (int k = 0; k < kGltfInfluences; ++k) {
        (*weights)(influences.joints[k], p) = influences.weights[k];
      }
    }
  }

 private:
  const SkinningField& field_;
};

// The glTF spec's rules that matter for this file (what the Khronos
// validator would check of them): buffer views and accessors in range and
// aligned, consistent attribute counts, POSITION min/max present and exact,
// unit normals, valid joints and normalised weights, indices in range, the
// skin's inverse bind matrices (MAT4, one per joint), a node forest, and
// animation samplers with strictly increasing inputs (with min/max) and
// outputs of matching count and type.
void ExpectStructurallyValid(const tinygltf::Model& model) {
  EXPECT_EQ(model.asset.version, "2.0");
  ASSERT_EQ(model.buffers.size(), 1u);
  const size_t buffer_size = model.buffers[0].data.size();
  for (const tinygltf::BufferView& view : model.bufferViews) {
    EXPECT_EQ(view.buffer, 0);
    EXPECT_GT(view.byteLength, 0u);
    EXPECT_LE(view.byteOffset + view.byteLength, buffer_size);
    EXPECT_EQ(view.byteOffset % 4, 0u);
    EXPECT_TRUE(view.byteStride == 0 ||
                (view.byteStride >= 4 && view.byteStride <= 252 &&
                 view.byteStride % 4 == 0));
  }
  for (const tinygltf::Accessor& accessor : model.accessors) {
    ASSERT_GE(accessor.bufferView, 0);
    ASSERT_LT(accessor.bufferView, static_cast<int>(model.bufferViews.size()));
    const tinygltf::BufferView& view = model.bufferViews[accessor.bufferView];
    const int components = tinygltf::GetNumComponentsInType(accessor.type);
    const int component_size =
        tinygltf::GetComponentSizeInBytes(accessor.componentType);
    ASSERT_GT(components, 0);
    ASSERT_GT(component_size, 0);
    EXPECT_GT(accessor.count, 0u);
    const size_t element_size = components * component_size;
    const size_t stride = view.byteStride == 0 ? element_size : view.byteStride;
    EXPECT_LE(
        accessor.byteOffset + stride * (accessor.count - 1) + element_size,
        view.byteLength);
    EXPECT_EQ((view.byteOffset + accessor.byteOffset) % component_size, 0u);
    if (!accessor.minValues.empty() || !accessor.maxValues.empty()) {
      EXPECT_EQ(accessor.minValues.size(), static_cast<size_t>(components));
      EXPECT_EQ(accessor.maxValues.size(), static_cast<size_t>(components));
    }
  }

  // The mesh.
  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(model.meshes[0].primitives.size(), 1u);
  const tinygltf::Primitive& primitive = AvatarPrimitive(model);
  EXPECT_EQ(primitive.mode, TINYGLTF_MODE_TRIANGLES);
  if (primitive.material >= 0) {
    EXPECT_LT(primitive.material, static_cast<int>(model.materials.size()));
  }
  for (const char* name : {"POSITION", "NORMAL", "JOINTS_0", "WEIGHTS_0"}) {
    ASSERT_EQ(primitive.attributes.count(name), 1u) << name;
  }
  const size_t num_vertices =
      model.accessors[primitive.attributes.at("POSITION")].count;
  for (const auto& [name, index] : primitive.attributes) {
    const tinygltf::Accessor& accessor = model.accessors.at(index);
    EXPECT_EQ(accessor.count, num_vertices) << name;
    EXPECT_EQ(model.bufferViews[accessor.bufferView].target,
              TINYGLTF_TARGET_ARRAY_BUFFER)
        << name;
    // Vertex attribute elements are 4-byte aligned.
    EXPECT_EQ(accessor.byteOffset % 4, 0u) << name;
  }
  const tinygltf::Accessor& position =
      model.accessors[primitive.attributes.at("POSITION")];
  EXPECT_EQ(position.type, TINYGLTF_TYPE_VEC3);
  EXPECT_EQ(position.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  ASSERT_EQ(position.minValues.size(), 3u);
  ASSERT_EQ(position.maxValues.size(), 3u);
  const std::vector<double> positions = AttributeValues(model, "POSITION");
  for (int a = 0; a < 3; ++a) {
    double min_value = positions[a], max_value = positions[a];
    for (size_t v = 0; v < num_vertices; ++v) {
      min_value = std::min(min_value, positions[3 * v + a]);
      max_value = std::max(max_value, positions[3 * v + a]);
    }
    EXPECT_EQ(position.minValues[a], min_value) << "axis " << a;
    EXPECT_EQ(position.maxValues[a], max_value) << "axis " << a;
  }
  const std::vector<double> normals = AttributeValues(model, "NORMAL");
  for (size_t v = 0; v < num_vertices; ++v) {
    ASSERT_NEAR(
        Eigen::Map<const Eigen::Vector3d>(&normals[3 * v]).norm(), 1.0, 1e-6)
        << "vertex " << v;
  }
  const tinygltf::Accessor& joints_accessor =
      model.accessors[primitive.attributes.at("JOINTS_0")];
  const tinygltf::Accessor& weights_accessor =
      model.accessors[primitive.attributes.at("WEIGHTS_0")];
  EXPECT_EQ(joints_accessor.type, TINYGLTF_TYPE_VEC4);
  EXPECT_TRUE(
      joints_accessor.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_BYTE ||
      joints_accessor.componentType == TINYGLTF_COMPONENT_TYPE_UNSIGNED_SHORT);
  EXPECT_EQ(weights_accessor.type, TINYGLTF_TYPE_VEC4);
  EXPECT_EQ(weights_accessor.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  ASSERT_EQ(model.skins.size(), 1u);
  const tinygltf::Skin& skin = model.skins[0];
  const std::vector<double> joints = AttributeValues(model, "JOINTS_0");
  const std::vector<double> weights = AttributeValues(model, "WEIGHTS_0");
  for (size_t v = 0; v < num_vertices; ++v) {
    double sum = 0.0;
    std::set<double> used;
    for (int k = 0; k < kGltfInfluences; ++k) {
      const double weight = weights[4 * v + k];
      ASSERT_GE(weight, 0.0) << "vertex " << v;
      sum += weight;
      ASSERT_LT(joints[4 * v + k], skin.joints.size()) << "vertex " << v;
      // A joint appears once among a vertex's non-zero weights.
      if (weight > 0.0) {
        ASSERT_TRUE(used.insert(joints[4 * v + k]).second) << "vertex " << v;
      }
    }
    ASSERT_NEAR(sum, 1.0, 1e-6) << "vertex " << v;
  }
  ASSERT_GE(primitive.indices, 0);
  const tinygltf::Accessor& indices_accessor =
      model.accessors[primitive.indices];
  EXPECT_EQ(indices_accessor.type, TINYGLTF_TYPE_SCALAR);
  EXPECT_EQ(model.bufferViews[indices_accessor.bufferView].target,
            TINYGLTF_TARGET_ELEMENT_ARRAY_BUFFER);
  EXPECT_EQ(indices_accessor.count % 3, 0u);
  for (const double index : AccessorValues(model, primitive.indices)) {
    ASSERT_LT(index, num_vertices);
  }

  // Nodes: a forest whose roots are the scene's nodes.
  const std::vector<int> parents = NodeParents(model);
  ASSERT_EQ(model.scenes.size(), 1u);
  EXPECT_EQ(model.defaultScene, 0);
  std::set<int> roots;
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    if (parents[n] < 0) roots.insert(static_cast<int>(n));
    const std::vector<double>& rotation = model.nodes[n].rotation;
    if (!rotation.empty()) {
      ASSERT_EQ(rotation.size(), 4u);
      EXPECT_NEAR(
          Eigen::Map<const Eigen::Vector4d>(rotation.data()).norm(), 1.0, 1e-9);
    }
  }
  EXPECT_EQ(
      std::set<int>(model.scenes[0].nodes.begin(), model.scenes[0].nodes.end()),
      roots);

  // The skin.
  const tinygltf::Accessor& inverse_binds =
      model.accessors.at(skin.inverseBindMatrices);
  EXPECT_EQ(inverse_binds.type, TINYGLTF_TYPE_MAT4);
  EXPECT_EQ(inverse_binds.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
  EXPECT_EQ(inverse_binds.count, skin.joints.size());
  EXPECT_EQ(std::set<int>(skin.joints.begin(), skin.joints.end()).size(),
            skin.joints.size());
  EXPECT_NE(std::find(skin.joints.begin(), skin.joints.end(), skin.skeleton),
            skin.joints.end());
  for (const Eigen::Matrix4d& matrix : InverseBindMatrices(model)) {
    EXPECT_EQ(matrix.row(3), Eigen::RowVector4d(0, 0, 0, 1));
  }
  int skinned_nodes = 0;
  for (size_t n = 0; n < model.nodes.size(); ++n) {
    if (model.nodes[n].skin < 0) continue;
    ++skinned_nodes;
    EXPECT_EQ(model.nodes[n].mesh, 0);
    EXPECT_LT(parents[n], 0) << "a skinned mesh node should be a root";
  }
  EXPECT_EQ(skinned_nodes, 1);

  // Animations.
  for (const tinygltf::Animation& animation : model.animations) {
    std::set<std::pair<int, std::string>> targets;
    for (const tinygltf::AnimationChannel& channel : animation.channels) {
      ASSERT_GE(channel.sampler, 0);
      ASSERT_LT(channel.sampler, static_cast<int>(animation.samplers.size()));
      ASSERT_GE(channel.target_node, 0);
      ASSERT_LT(channel.target_node, static_cast<int>(model.nodes.size()));
      EXPECT_TRUE(
          targets.insert({channel.target_node, channel.target_path}).second);
      const tinygltf::AnimationSampler& sampler =
          animation.samplers[channel.sampler];
      EXPECT_EQ(sampler.interpolation, "LINEAR");
      const tinygltf::Accessor& input = model.accessors.at(sampler.input);
      const tinygltf::Accessor& output = model.accessors.at(sampler.output);
      EXPECT_EQ(input.type, TINYGLTF_TYPE_SCALAR);
      EXPECT_EQ(input.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
      ASSERT_EQ(input.minValues.size(), 1u);
      ASSERT_EQ(input.maxValues.size(), 1u);
      const std::vector<double> times = AccessorValues(model, sampler.input);
      EXPECT_EQ(input.minValues[0], times.front());
      EXPECT_EQ(input.maxValues[0], times.back());
      EXPECT_GE(times.front(), 0.0);
      for (size_t k = 1; k < times.size(); ++k) {
        EXPECT_GT(times[k], times[k - 1]) << "keyframe " << k;
      }
      EXPECT_EQ(output.count, input.count);
      EXPECT_EQ(output.componentType, TINYGLTF_COMPONENT_TYPE_FLOAT);
      if (channel.target_path == "rotation") {
        EXPECT_EQ(output.type, TINYGLTF_TYPE_VEC4);
        const std::vector<double> values =
            AccessorValues(model, sampler.output);
        for (size_t k = 0; k < output.count; ++k) {
          EXPECT_NEAR(Eigen::Map<const Eigen::Vector4d>(&values[4 * k]).norm(),
                      1.0,
                      1e-6);
        }
      } else {
        EXPECT_EQ(channel.target_path, "translation");
        EXPECT_EQ(output.type, TINYGLTF_TYPE_VEC3);
      }
    }
  }
}

TEST(GltfExport, LargestInfluencesAreTheFourLargestRenormalised) {
  Eigen::VectorXd weights = Eigen::VectorXd::Zero(kNumJoints);
  weights[3] = 0.1;
  weights[7] = 0.4;
  weights[8] = 0.1;  // Ties with joint 3: the lower joint comes first.
  weights[20] = 0.2;
  weights[22] = 0.05;
  weights[23] = 0.15;
  const VertexInfluences influences = LargestInfluences(weights);
  EXPECT_EQ(influences.joints, (std::array<int, 4>{7, 20, 23, 3}));
  const double sum = 0.4 + 0.2 + 0.15 + 0.1;
  EXPECT_NEAR(influences.weights[0], 0.4 / sum, 1e-15);
  EXPECT_NEAR(influences.weights[3], 0.1 / sum, 1e-15);
  EXPECT_NEAR(influences.weights[0] + influences.weights[1] +
                  influences.weights[2] + influences.weights[3],
              1.0,
              1e-15);
}

// Acceptance test 1: the file loads back without errors or warnings, with the
// body model's 24 joints (names, parents), the network's 4 largest weights
// per vertex and the inverse bind matrices of the canonical joints.
TEST(GltfExport, LoadsBackWithTheSkeletonAndTheSkin) {
  const Scene& scene = GetScene();
  ASSERT_TRUE(scene.loaded) << scene.load_error;
  EXPECT_EQ(scene.load_error, "");
  EXPECT_EQ(scene.load_warning, "");
  EXPECT_EQ(scene.glb.substr(0, 4), "glTF");
  const tinygltf::Model& model = scene.model;
  // A matte material (the default one is metallic and renders black).
  ASSERT_EQ(model.meshes.size(), 1u);
  ASSERT_EQ(model.meshes[0].primitives.size(), 1u);
  const int material = model.meshes[0].primitives[0].material;
  ASSERT_EQ(material, 0);
  EXPECT_EQ(model.materials.at(material).pbrMetallicRoughness.metallicFactor,
            0.0);
  ASSERT_EQ(model.skins.size(), 1u);
  const tinygltf::Skin& skin = model.skins[0];
  ASSERT_EQ(skin.joints.size(), static_cast<size_t>(kNumJoints));
  const std::vector<int> node_parents = NodeParents(model);
  for (int i = 0; i < kNumJoints; ++i) {
    const int node = skin.joints[i];
    EXPECT_EQ(model.nodes.at(node).name, kJointNames[i]);
    const int parent = node_parents.at(node);
    if (scene.body.parents[i] < 0) {
      EXPECT_EQ(parent, -1) << kJointNames[i];
      EXPECT_EQ(skin.skeleton, node);
    } else {
      EXPECT_EQ(parent, skin.joints.at(scene.body.parents[i]))
          << kJointNames[i];
    }
  }

  // Inverse bind matrices: the inverses of the canonical joints' global
  // transforms, G_i(canonical) [I | j_i] (the bone transform before the rest
  // joint is taken out).
  const BodyPoser poser(scene.body, scene.avatar.betas);
  const CanonicalSkeleton skeleton(poser, scene.avatar.canonical_pose);
  const std::vector<Eigen::Matrix4d> inverse_binds = InverseBindMatrices(model);
  ASSERT_EQ(inverse_binds.size(), static_cast<size_t>(kNumJoints));
  for (int i = 0; i < kNumJoints; ++i) {
    Eigen::Matrix4d global = Eigen::Matrix4d::Identity();
    global.topRows<3>() = skeleton.canonical_transforms()[i];
    global.topRightCorner<3, 1>() +=
        global.topLeftCorner<3, 3>() * poser.rest_joints().row(i).transpose();
    EXPECT_LT((inverse_binds[i] - global.inverse()).cwiseAbs().maxCoeff(), 1e-6)
        << kJointNames[i];
  }
  // The bind pose: the nodes' own transforms give identity joint matrices.
  for (const Eigen::Matrix4d& joint_matrix : JointMatrices(model, -1)) {
    EXPECT_LT(
        (joint_matrix - Eigen::Matrix4d::Identity()).cwiseAbs().maxCoeff(),
        1e-6);
  }

  // The vertices and their 4 weights: the network's at the canonical vertex.
  const std::vector<double> positions = AttributeValues(model, "POSITION");
  const std::vector<double> joints = AttributeValues(model, "JOINTS_0");
  const std::vector<double> weights = AttributeValues(model, "WEIGHTS_0");
  const int num_vertices = scene.canonical.num_vertices();
  ASSERT_EQ(positions.size(), 3u * num_vertices);
  const SkinningNetwork network(scene.avatar.skinning_options);
  const NetworkSkinningField field(network,
                                   scene.avatar.skinning_parameters.data());
  Eigen::Matrix3Xd canonical(3, num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    canonical.col(v) = scene.canonical.vertices[v];
    ASSERT_LT((Eigen::Map<const Eigen::Vector3d>(&positions[3 * v]) -
               scene.canonical.vertices[v])
                  .norm(),
              1e-6);
  }
  const Eigen::MatrixXd network_weights = field.Weights(canonical);
  for (int v = 0; v < num_vertices; ++v) {
    const VertexInfluences expected = LargestInfluences(network_weights.col(v));
    double sum = 0.0;
    for (int k = 0; k < kGltfInfluences; ++k) {
      ASSERT_EQ(joints[4 * v + k], expected.joints[k]) << "vertex " << v;
      ASSERT_NEAR(weights[4 * v + k], expected.weights[k], 1e-6);
      sum += weights[4 * v + k];
    }
    ASSERT_NEAR(sum, 1.0, 1e-6) << "vertex " << v;
  }
  EXPECT_EQ(AccessorValues(model, AvatarPrimitive(model).indices).size(),
            3u * scene.canonical.num_faces());
}

// Acceptance test 2: glTF's skinning of the file at a frame of its animation
// (joint matrices from the animated node transforms and the inverse bind
// matrices; v' = sum_j w_j M_j v with the file's 4 weights) is the library's
// forward skinning of the canonical vertex with the same 4 weights.
TEST(GltfExport, GltfSkinningOfAnAnimationFrameIsTheLibrarysForwardSkinning) {
  const Scene& scene = GetScene();
  ASSERT_TRUE(scene.loaded) << scene.load_error;
  const tinygltf::Model& model = scene.model;
  ASSERT_EQ(model.animations.size(), 1u);
  EXPECT_EQ(model.animations[0].name, "reach");
  // 24 rotation channels and the root's translation.
  EXPECT_EQ(model.animations[0].channels.size(),
            static_cast<size_t>(kNumJoints + 1));
  const std::vector<double> times =
      AccessorValues(model, model.animations[0].samplers.at(0).input);
  ASSERT_EQ(times.size(), static_cast<size_t>(kMotionFrames));
  for (int k = 0; k < kMotionFrames; ++k) {
    EXPECT_NEAR(times[k], k / 30.0, 1e-7);
  }

  // Consecutive rotation keyframes in the same hemisphere (q and -q are the
  // same rotation; interpolation between them would take the long way).
  for (const tinygltf::AnimationChannel& channel :
       model.animations[0].channels) {
    if (channel.target_path != "rotation") continue;
    const std::vector<double> rotations = AccessorValues(
        model, model.animations[0].samplers.at(channel.sampler).output);
    for (int k = 1; k < kMotionFrames; ++k) {
      EXPECT_GE(
          Eigen::Map<const Eigen::Vector4d>(&rotations[4 * k])
              .dot(Eigen::Map<const Eigen::Vector4d>(&rotations[4 * (k - 1)])),
          0.0)
          << "node " << channel.target_node << ", keyframe " << k;
    }
  }

  const std::vector<double> positions = AttributeValues(model, "POSITION");
  const std::vector<double> joints = AttributeValues(model, "JOINTS_0");
  const std::vector<double> weights = AttributeValues(model, "WEIGHTS_0");
  const int num_vertices = static_cast<int>(positions.size() / 3);
  Eigen::Matrix3Xd canonical(3, num_vertices);
  for (int v = 0; v < num_vertices; ++v) {
    canonical.col(v) = Eigen::Map<const Eigen::Vector3d>(&positions[3 * v]);
  }
  const SkinningNetwork network(scene.avatar.skinning_options);
  const NetworkSkinningField network_field(
      network, scene.avatar.skinning_parameters.data());
  const LargestInfluencesField field(network_field);
  const CanonicalSkeleton skeleton(BodyPoser(scene.body, scene.avatar.betas),
                                   scene.avatar.canonical_pose);
  for (const int frame : {1, kMotionFrames - 1}) {
    const FieldSkinning skinning(
        field,
        skeleton.Bones(scene.motion.poses[frame],
                       scene.motion.translations[frame]));
    const Eigen::Matrix3Xd expected = skinning.Deform(canonical);
    const std::vector<Eigen::Matrix4d> joint_matrices =
        JointMatrices(model, frame);
    double worst = 0.0, largest_motion = 0.0;
    for (int v = 0; v < num_vertices; ++v) {
      Eigen::Matrix4d blended = Eigen::Matrix4d::Zero();
      for (int k = 0; k < kGltfInfluences; ++k) {
        blended += weights[4 * v + k] *
                   joint_matrices.at(static_cast<int>(joints[4 * v + k]));
      }
      const Eigen::Vector3d posed =
          (blended * canonical.col(v).homogeneous()).head<3>();
      worst = std::max(worst, (posed - expected.col(v)).norm());
      largest_motion =
          std::max(largest_motion, (posed - canonical.col(v)).norm());
    }
    printf("frame %d: worst |glTF - library| %.2g m, largest motion %.2f m\n",
           frame,
           worst,
           largest_motion);
    EXPECT_LT(worst, 1e-5) << "frame " << frame;
    EXPECT_GT(largest_motion, 0.1) << "frame " << frame;  // Non-trivial pose.
  }
}

// Acceptance test 3: the spec's structural rules (see above).
TEST(GltfExport, IsStructurallyValid) {
  const Scene& scene = GetScene();
  ASSERT_TRUE(scene.loaded) << scene.load_error;
  ExpectStructurallyValid(scene.model);
}

// `glb` loaded by tinygltf into `model`, without a warning.
void LoadGlb(const std::string& glb, tinygltf::Model* model) {
  std::string error, warning;
  tinygltf::TinyGLTF loader;
  ASSERT_TRUE(loader.LoadBinaryFromMemory(
      model,
      &error,
      &warning,
      reinterpret_cast<const unsigned char*>(glb.data()),
      static_cast<unsigned int>(glb.size())))
      << error;
  EXPECT_EQ(warning, "");
}

TEST(GltfExport, WithoutAMotionHasNoAnimationAndIsValid) {
  const Scene& scene = GetScene();
  const std::string glb =
      RiggedGltfBinary(scene.avatar, scene.body, scene.canonical, nullptr);
  tinygltf::Model model;
  ASSERT_NO_FATAL_FAILURE(LoadGlb(glb, &model));
  EXPECT_TRUE(model.animations.empty());
  ExpectStructurallyValid(model);
}

TEST(GltfExport, VertexColoursBecomeLinearColor0) {
  const Scene& scene = GetScene();
  // The uncoloured export has no colour attribute and a grey material.
  EXPECT_EQ(AvatarPrimitive(scene.model).attributes.count("COLOR_0"), 0u);
  TriangleMesh colored = scene.canonical;
  for (int v = 0; v < colored.num_vertices(); ++v) {
    colored.vertex_colors.emplace_back(
        (v % 11) / 10.0f, 0.5f, v % 2 == 0 ? 0.0f : 1.0f);
  }
  const std::string glb =
      RiggedGltfBinary(scene.avatar, scene.body, colored, nullptr);
  tinygltf::Model model;
  ASSERT_NO_FATAL_FAILURE(LoadGlb(glb, &model));
  ExpectStructurallyValid(model);
  const std::vector<double> colors = AttributeValues(model, "COLOR_0");
  ASSERT_EQ(colors.size(), 3u * colored.num_vertices());
  // sRGB to linear: 0 and 1 stay, 0.5 becomes 0.214.
  for (int v = 0; v < colored.num_vertices(); ++v) {
    const float r = colored.vertex_colors[v].x();
    const double expected_r =
        r <= 0.04045 ? r / 12.92 : std::pow((r + 0.055) / 1.055, 2.4);
    EXPECT_NEAR(colors[3 * v], expected_r, 1e-6) << v;
    EXPECT_NEAR(colors[3 * v + 1], 0.21404, 1e-4) << v;
    EXPECT_EQ(colors[3 * v + 2], v % 2 == 0 ? 0.0 : 1.0) << v;
  }
  // COLOR_0 multiplies the base colour, which is then white.
  const int material = AvatarPrimitive(model).material;
  ASSERT_GE(material, 0);
  EXPECT_EQ(model.materials[material].pbrMetallicRoughness.baseColorFactor,
            std::vector<double>({1.0, 1.0, 1.0, 1.0}));
}

}  // namespace
}  // namespace pina
