#include "pina_ceres/fit/avatar.h"

#include <glog/logging.h>

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <fstream>
#include <opencv2/core.hpp>
#include <opencv2/core/persistence.hpp>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {
namespace {

static_assert(__BYTE_ORDER__ == __ORDER_LITTLE_ENDIAN__,
              "weights are stored little endian");

const char kMagic[] = "pina_avatar";

template <typename T>
std::vector<T> ToVector(const Eigen::Matrix<T, Eigen::Dynamic, 1>& vector) {
  return std::vector<T>(vector.data(), vector.data() + vector.size());
}

std::string HeaderJson(const Avatar& avatar) {
  cv::FileStorage storage(".json",
                          cv::FileStorage::WRITE | cv::FileStorage::MEMORY |
                              cv::FileStorage::FORMAT_JSON);
  storage << "format_version"
          << (avatar.has_color() ? kAvatarFormatVersion : 1);
  const ShapeNetworkOptions& shape = avatar.shape_options;
  storage << "shape"
          << "{";
  storage << "hidden_widths" << shape.hidden_widths << "skip_layers"
          << shape.skip_layers;
  storage << "num_frequencies" << shape.num_frequencies;
  storage << "pose_conditioning" << static_cast<int>(shape.pose_conditioning);
  storage << "softplus_beta" << shape.softplus_beta;
  storage << "num_parameters"
          << static_cast<int>(avatar.shape_parameters.size());
  storage << "}";
  const SkinningNetworkOptions& skinning = avatar.skinning_options;
  storage << "skinning"
          << "{";
  storage << "hidden_widths" << skinning.hidden_widths << "skip_layers"
          << skinning.skip_layers;
  storage << "softplus_beta" << skinning.softplus_beta << "logit_scale"
          << skinning.logit_scale;
  storage << "num_bones" << skinning.num_bones;
  storage << "num_parameters"
          << static_cast<int>(avatar.skinning_parameters.size());
  storage << "}";
  storage << "body_model" << avatar.body_model;
  storage << "betas" << ToVector<double>(avatar.betas);
  storage << "canonical_pose"
          << ToVector<double>(Eigen::VectorXd(avatar.canonical_pose));
  if (avatar.has_color()) {
    storage << "color"
            << "{";
    storage << "num_vertices" << avatar.color_mesh.num_vertices();
    storage << "num_faces" << avatar.color_mesh.num_faces();
    storage << "}";
  }
  std::string json = storage.releaseAndGetString();
  // One line: JSON whitespace is free, and the header ends at the first
  // newline.
  std::replace(json.begin(), json.end(), '\n', ' ');
  return json;
}

// Reads node `key` of `parent` into `value`, or throws naming the file and the
// key.
template <typename T>
void ReadKey(const cv::FileNode& parent,
             const std::string& key,
             const std::string& path,
             T* value) {
  const cv::FileNode node = parent[key];
  PINA_INPUT_CHECK(!node.empty(), path, ": avatar header has no '", key, "'");
  node >> *value;
}

// Bytes of the colour block for a mesh of this size.
size_t ColorBlockBytes(int64_t num_vertices, int64_t num_faces) {
  return static_cast<size_t>(num_vertices) * (3 * sizeof(double) + 3) +
         static_cast<size_t>(num_faces) * 3 * sizeof(int32_t);
}

void WriteColorBlock(const TriangleMesh& mesh, std::ostream* stream) {
  for (const Eigen::Vector3d& vertex : mesh.vertices) {
    stream->write(reinterpret_cast<const char*>(vertex.data()),
                  3 * sizeof(double));
  }
  for (const Eigen::Vector3f& color : mesh.vertex_colors) {
    for (int c = 0; c < 3; ++c) {
      const char byte = static_cast<char>(static_cast<uint8_t>(
          std::lround(255.0f * std::clamp(color[c], 0.0f, 1.0f))));
      stream->put(byte);
    }
  }
  for (const Eigen::Vector3i& face : mesh.faces) {
    const int32_t corners[3] = {face[0], face[1], face[2]};
    stream->write(reinterpret_cast<const char*>(corners), sizeof(corners));
  }
}

TriangleMesh ReadColorBlock(const char* data,
                            int num_vertices,
                            int num_faces,
                            const std::string& path) {
  TriangleMesh mesh;
  mesh.vertices.resize(num_vertices);
  mesh.vertex_colors.resize(num_vertices);
  mesh.faces.resize(num_faces);
  for (int v = 0; v < num_vertices; ++v) {
    std::memcpy(mesh.vertices[v].data(), data, 3 * sizeof(double));
    data += 3 * sizeof(double);
  }
  for (int v = 0; v < num_vertices; ++v) {
    for (int c = 0; c < 3; ++c) {
      mesh.vertex_colors[v][c] = static_cast<uint8_t>(*data++) / 255.0f;
    }
  }
  for (int f = 0; f < num_faces; ++f) {
    int32_t corners[3];
    std::memcpy(corners, data, sizeof(corners));
    data += sizeof(corners);
    for (int k = 0; k < 3; ++k) {
      PINA_INPUT_CHECK(corners[k] >= 0 && corners[k] < num_vertices,
                       path,
                       ": colour mesh face ",
                       f,
                       " has vertex ",
                       corners[k],
                       " out of range");
      mesh.faces[f][k] = corners[k];
    }
  }
  return mesh;
}

}  // namespace

void WriteAvatar(const std::string& path, const Avatar& avatar) {
  CHECK_EQ(static_cast<int>(avatar.shape_parameters.size()),
           ShapeNetwork(avatar.shape_options).num_parameters());
  CHECK_EQ(static_cast<int>(avatar.skinning_parameters.size()),
           SkinningNetwork(avatar.skinning_options).num_parameters());
  CHECK(avatar.body_model.find('\n') == std::string::npos);
  CHECK_EQ(avatar.color_mesh.vertex_colors.size(),
           avatar.color_mesh.vertices.size());
  const std::string header = HeaderJson(avatar);
  WriteFileAtomically(path, [&](const std::string& temp_path) {
    std::ofstream stream(temp_path, std::ios::binary);
    stream << kMagic << '\n' << header << '\n';
    for (const std::vector<double>* weights :
         {&avatar.shape_parameters, &avatar.skinning_parameters}) {
      stream.write(
          reinterpret_cast<const char*>(weights->data()),
          static_cast<std::streamsize>(weights->size() * sizeof(double)));
    }
    if (avatar.has_color()) WriteColorBlock(avatar.color_mesh, &stream);
    PINA_INPUT_CHECK(stream.good(), temp_path, ": cannot write the avatar");
  });
}

Avatar ReadAvatar(const std::string& path) {
  RequireFile(path, "avatar file");
  const std::string contents = ReadFileToString(path);
  const size_t magic_end = contents.find('\n');
  PINA_INPUT_CHECK(
      magic_end != std::string::npos && contents.substr(0, magic_end) == kMagic,
      path,
      ": not a pina avatar file (expected the first line '",
      kMagic,
      "')");
  const size_t header_end = contents.find('\n', magic_end + 1);
  PINA_INPUT_CHECK(
      header_end != std::string::npos, path, ": truncated avatar header");
  const std::string header =
      contents.substr(magic_end + 1, header_end - magic_end - 1);

  Avatar avatar;
  int shape_count = 0, skinning_count = 0;
  int color_vertices = 0, color_faces = 0;
  try {
    const cv::FileStorage storage(header,
                                  cv::FileStorage::READ |
                                      cv::FileStorage::MEMORY |
                                      cv::FileStorage::FORMAT_JSON);
    const cv::FileNode root = storage.root();
    int version = 0;
    ReadKey(root, "format_version", path, &version);
    PINA_INPUT_CHECK(version == 1 || version == kAvatarFormatVersion,
                     path,
                     ": avatar format version ",
                     version,
                     ", this build reads versions 1 to ",
                     kAvatarFormatVersion);
    const cv::FileNode color = root["color"];
    PINA_INPUT_CHECK(color.empty() == (version == 1),
                     path,
                     version == 1 ? ": avatar format version 1 has no 'color'"
                                  : ": avatar header has no 'color'");
    if (!color.empty()) {
      ReadKey(color, "num_vertices", path, &color_vertices);
      ReadKey(color, "num_faces", path, &color_faces);
      PINA_INPUT_CHECK(color_vertices > 0 && color_faces >= 0,
                       path,
                       ": avatar header has an empty colour mesh");
    }
    const cv::FileNode shape = root["shape"];
    const cv::FileNode skinning = root["skinning"];
    PINA_INPUT_CHECK(!shape.empty() && !skinning.empty(),
                     path,
                     ": avatar header lacks 'shape' or 'skinning'");
    ShapeNetworkOptions& shape_options = avatar.shape_options;
    int pose_conditioning = 0;
    ReadKey(shape, "hidden_widths", path, &shape_options.hidden_widths);
    shape_options.skip_layers.clear();
    shape["skip_layers"] >> shape_options.skip_layers;
    ReadKey(shape, "num_frequencies", path, &shape_options.num_frequencies);
    ReadKey(shape, "pose_conditioning", path, &pose_conditioning);
    shape_options.pose_conditioning = pose_conditioning != 0;
    ReadKey(shape, "softplus_beta", path, &shape_options.softplus_beta);
    ReadKey(shape, "num_parameters", path, &shape_count);
    SkinningNetworkOptions& skinning_options = avatar.skinning_options;
    ReadKey(skinning, "hidden_widths", path, &skinning_options.hidden_widths);
    skinning_options.skip_layers.clear();
    skinning["skip_layers"] >> skinning_options.skip_layers;
    ReadKey(skinning, "softplus_beta", path, &skinning_options.softplus_beta);
    ReadKey(skinning, "logit_scale", path, &skinning_options.logit_scale);
    ReadKey(skinning, "num_bones", path, &skinning_options.num_bones);
    ReadKey(skinning, "num_parameters", path, &skinning_count);
    root["body_model"] >> avatar.body_model;
    std::vector<double> betas, canonical_pose;
    root["betas"] >> betas;
    ReadKey(root, "canonical_pose", path, &canonical_pose);
    PINA_INPUT_CHECK(canonical_pose.size() == kNumPoseParameters,
                     path,
                     ": canonical_pose has ",
                     canonical_pose.size(),
                     " values, expected ",
                     kNumPoseParameters);
    avatar.betas =
        Eigen::Map<const Eigen::VectorXd>(betas.data(), betas.size());
    avatar.canonical_pose = Eigen::Map<const PoseVector>(canonical_pose.data());
  } catch (const cv::Exception& error) {
    throw InputError(
        StrCat(path, ": cannot parse the avatar header (", error.err, ")"));
  }
  // Options that would make the network constructors CHECK-fail are input
  // errors here.
  const auto positive = [](const std::vector<int>& widths) {
    return !widths.empty() && std::all_of(widths.begin(),
                                          widths.end(),
                                          [](int width) { return width > 0; });
  };
  PINA_INPUT_CHECK(positive(avatar.shape_options.hidden_widths) &&
                       positive(avatar.skinning_options.hidden_widths) &&
                       avatar.shape_options.num_frequencies >= 0 &&
                       avatar.shape_options.softplus_beta > 0 &&
                       avatar.skinning_options.softplus_beta > 0 &&
                       avatar.skinning_options.num_bones == kNumJoints,
                   path,
                   ": avatar header has invalid network options");
  for (const auto& [skips, layers] :
       {std::make_pair(avatar.shape_options.skip_layers,
                       avatar.shape_options.hidden_widths.size()),
        std::make_pair(avatar.skinning_options.skip_layers,
                       avatar.skinning_options.hidden_widths.size())}) {
    for (int skip : skips) {
      PINA_INPUT_CHECK(skip >= 1 && skip <= static_cast<int>(layers),
                       path,
                       ": avatar header has skip layer ",
                       skip,
                       " out of range");
    }
  }
  const int expected_shape =
      ShapeNetwork(avatar.shape_options).num_parameters();
  const int expected_skinning =
      SkinningNetwork(avatar.skinning_options).num_parameters();
  PINA_INPUT_CHECK(
      shape_count == expected_shape && skinning_count == expected_skinning,
      path,
      ": avatar header announces ",
      shape_count,
      " + ",
      skinning_count,
      " weights but its network options need ",
      expected_shape,
      " + ",
      expected_skinning);
  const size_t expected_bytes =
      (static_cast<size_t>(expected_shape) + expected_skinning) *
      sizeof(double);
  const size_t color_bytes = ColorBlockBytes(color_vertices, color_faces);
  const size_t weight_bytes = contents.size() - header_end - 1;
  PINA_INPUT_CHECK(weight_bytes == expected_bytes + color_bytes,
                   path,
                   ": avatar holds ",
                   weight_bytes,
                   " bytes of weights",
                   color_bytes > 0 ? " and colour" : "",
                   ", expected ",
                   expected_bytes + color_bytes,
                   " (truncated or not written by this format version)");
  const char* data = contents.data() + header_end + 1;
  avatar.shape_parameters.resize(expected_shape);
  avatar.skinning_parameters.resize(expected_skinning);
  std::memcpy(
      avatar.shape_parameters.data(), data, expected_shape * sizeof(double));
  std::memcpy(avatar.skinning_parameters.data(),
              data + expected_shape * sizeof(double),
              expected_skinning * sizeof(double));
  if (color_vertices > 0) {
    avatar.color_mesh = ReadColorBlock(
        data + expected_bytes, color_vertices, color_faces, path);
  }
  return avatar;
}

void CheckAvatarMatchesBody(const Avatar& avatar,
                            const std::string& avatar_path,
                            const BodyModel& body) {
  PINA_INPUT_CHECK(avatar.skinning_options.num_bones == kNumJoints,
                   avatar_path,
                   ": the skinning network has ",
                   avatar.skinning_options.num_bones,
                   " bones, expected ",
                   kNumJoints);
  PINA_INPUT_CHECK(avatar.betas.size() <= body.num_betas(),
                   avatar_path,
                   ": ",
                   avatar.betas.size(),
                   " betas but the body model has ",
                   body.num_betas());
}

BodyModel LoadAvatarBodyModel(const Avatar& avatar,
                              const std::string& avatar_path,
                              const std::string& body_model_path) {
  BodyModel body = LoadBodyModelOrDefault(
      body_model_path.empty() ? avatar.body_model : body_model_path);
  CheckAvatarMatchesBody(avatar, avatar_path, body);
  return body;
}

}  // namespace pina
