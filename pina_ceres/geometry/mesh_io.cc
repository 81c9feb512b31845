// Reading and writing meshes and point clouds: PLY (a generic element and
// property parser, binary little-endian and ASCII) and OBJ; the supported
// subset of each format is in mesh_io.h.
#include "pina_ceres/geometry/mesh_io.h"

#include <glog/logging.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>

#include "pina_ceres/util/error.h"
#include "pina_ceres/util/file.h"

namespace pina {

namespace {

std::string Lowercase(std::string s) {
  for (char& c : s)
    c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return s;
}

std::string Extension(const std::string& path) {
  const size_t dot = path.find_last_of('.');
  const size_t slash = path.find_last_of('/');
  if (dot == std::string::npos || (slash != std::string::npos && dot < slash))
    return "";
  return Lowercase(path.substr(dot));
}

// ---------------------------------------------------------------------------------------
// PLY reading: a generic element/property parser; callers pick the properties
// they need.

enum class PlyType {
  kInt8,
  kUint8,
  kInt16,
  kUint16,
  kInt32,
  kUint32,
  kFloat32,
  kFloat64
};

bool ParsePlyType(const std::string& name, PlyType* type) {
  static const struct {
    const char* name;
    PlyType type;
  } kTypes[] = {{"char", PlyType::kInt8},
                {"int8", PlyType::kInt8},
                {"uchar", PlyType::kUint8},
                {"uint8", PlyType::kUint8},
                {"short", PlyType::kInt16},
                {"int16", PlyType::kInt16},
                {"ushort", PlyType::kUint16},
                {"uint16", PlyType::kUint16},
                {"int", PlyType::kInt32},
                {"int32", PlyType::kInt32},
                {"uint", PlyType::kUint32},
                {"uint32", PlyType::kUint32},
                {"float", PlyType::kFloat32},
                {"float32", PlyType::kFloat32},
                {"double", PlyType::kFloat64},
                {"float64", PlyType::kFloat64}};
  for (const auto& entry : kTypes) {
    if (name == entry.name) {
      *type = entry.type;
      return true;
    }
  }
  return false;
}

bool IsIntegerType(PlyType type) {
  return type != PlyType::kFloat32 && type != PlyType::kFloat64;
}

struct PlyProperty {
  std::string name;
  PlyType type = PlyType::kFloat32;
  bool is_list = false;
  PlyType count_type = PlyType::kUint8;
};

struct PlyElement {
  std::string name;
  int64_t count = 0;
  std::vector<PlyProperty> properties;
};

// Reads the values of a PLY body, binary little-endian or ASCII, one at a time.
class PlyValueReader {
 public:
  PlyValueReader(const std::string& path,
                 const std::string& data,
                 size_t offset,
                 bool binary)
      : path_(path), data_(data), position_(offset), binary_(binary) {}

  double Read(PlyType type) {
    if (binary_) return ReadBinary(type);
    return ReadAscii(type);
  }

 private:
  template <typename T>
  double Load() {
    PINA_INPUT_CHECK(
        position_ + sizeof(T) <= data_.size(),
        path_,
        ": truncated PLY data (expected more binary values at byte ",
        position_,
        " of ",
        data_.size(),
        ")");
    T value;
    std::memcpy(&value, data_.data() + position_, sizeof(T));
    position_ += sizeof(T);
    return static_cast<double>(value);
  }

  double ReadBinary(PlyType type) {
    // x86/ARM hosts are little-endian, so the bytes load directly.
    switch (type) {
      case PlyType::kInt8:
        return Load<int8_t>();
      case PlyType::kUint8:
        return Load<uint8_t>();
      case PlyType::kInt16:
        return Load<int16_t>();
      case PlyType::kUint16:
        return Load<uint16_t>();
      case PlyType::kInt32:
        return Load<int32_t>();
      case PlyType::kUint32:
        return Load<uint32_t>();
      case PlyType::kFloat32:
        return Load<float>();
      case PlyType::kFloat64:
        return Load<double>();
    }
    return 0;
  }

  double ReadAscii(PlyType type) {
    while (position_ < data_.size() &&
           std::isspace(static_cast<unsigned char>(data_[position_]))) {
      ++position_;
    }
    PINA_INPUT_CHECK(position_ < data_.size(),
                     path_,
                     ": truncated PLY data (expected more ASCII values)");
    size_t end = position_;
    while (end < data_.size() &&
           !std::isspace(static_cast<unsigned char>(data_[end]))) {
      ++end;
    }
    const std::string token = data_.substr(position_, end - position_);
    char* parse_end = nullptr;
    errno = 0;
    const double value = std::strtod(token.c_str(), &parse_end);
    PINA_INPUT_CHECK(
        parse_end == token.c_str() + token.size() && errno != ERANGE,
        path_,
        ": malformed PLY value '",
        token,
        "'");
    PINA_INPUT_CHECK(!IsIntegerType(type) || value == std::floor(value),
                     path_,
                     ": expected an integer PLY value, got '",
                     token,
                     "'");
    position_ = end;
    return value;
  }

  const std::string& path_;
  const std::string& data_;
  size_t position_;
  bool binary_;
};

struct PlyFile {
  bool binary = false;
  std::vector<PlyElement> elements;
  size_t data_offset = 0;
};

PlyFile ParsePlyHeader(const std::string& path, const std::string& data) {
  PlyFile ply;
  size_t position = 0;
  auto next_line = [&](std::string* line) {
    if (position >= data.size()) return false;
    size_t end = data.find('\n', position);
    if (end == std::string::npos) end = data.size();
    *line = data.substr(position, end - position);
    if (!line->empty() && line->back() == '\r') line->pop_back();
    position = std::min(end + 1, data.size());
    return true;
  };
  std::string line;
  PINA_INPUT_CHECK(next_line(&line) && line == "ply",
                   path,
                   ": not a PLY file (expected 'ply' on the first line)");
  bool has_format = false;
  bool has_end = false;
  while (next_line(&line)) {
    std::istringstream tokens(line);
    std::string keyword;
    tokens >> keyword;
    if (keyword.empty() || keyword == "comment" || keyword == "obj_info")
      continue;
    if (keyword == "format") {
      std::string format, version;
      tokens >> format >> version;
      PINA_INPUT_CHECK(format == "ascii" || format == "binary_little_endian",
                       path,
                       ": unsupported PLY format '",
                       format,
                       "' (expected ascii or binary_little_endian)");
      ply.binary = format == "binary_little_endian";
      has_format = true;
    } else if (keyword == "element") {
      PlyElement element;
      tokens >> element.name >> element.count;
      PINA_INPUT_CHECK(!tokens.fail() && element.count >= 0,
                       path,
                       ": malformed PLY header line '",
                       line,
                       "'");
      ply.elements.push_back(element);
    } else if (keyword == "property") {
      PINA_INPUT_CHECK(!ply.elements.empty(),
                       path,
                       ": PLY property before any element: '",
                       line,
                       "'");
      PlyProperty property;
      std::string type_name;
      tokens >> type_name;
      if (type_name == "list") {
        std::string count_type, item_type;
        tokens >> count_type >> item_type >> property.name;
        property.is_list = true;
        PINA_INPUT_CHECK(!tokens.fail() &&
                             ParsePlyType(count_type, &property.count_type) &&
                             IsIntegerType(property.count_type) &&
                             ParsePlyType(item_type, &property.type),
                         path,
                         ": malformed PLY list property '",
                         line,
                         "'");
      } else {
        tokens >> property.name;
        PINA_INPUT_CHECK(
            !tokens.fail() && ParsePlyType(type_name, &property.type),
            path,
            ": malformed PLY property '",
            line,
            "'");
      }
      ply.elements.back().properties.push_back(property);
    } else if (keyword == "end_header") {
      has_end = true;
      break;
    } else {
      PINA_INPUT_CHECK(false, path, ": unknown PLY header line '", line, "'");
    }
  }
  PINA_INPUT_CHECK(has_format, path, ": PLY header without a format line");
  PINA_INPUT_CHECK(has_end, path, ": PLY header without end_header");
  ply.data_offset = position;
  return ply;
}

// The data of a PLY file that pina_ceres uses: vertex properties and face index
// lists.
struct PlyContents {
  std::vector<Eigen::Vector3d> points;
  std::vector<Eigen::Vector3d> normals;
  std::vector<Eigen::Vector3f> colors;
  std::vector<float> confidence;
  std::vector<Eigen::Vector3i> faces;
};

PlyContents ReadPly(const std::string& path) {
  const std::string data = ReadFileToString(path);
  const PlyFile ply = ParsePlyHeader(path, data);
  PlyValueReader reader(path, data, ply.data_offset, ply.binary);
  PlyContents contents;
  bool has_vertex = false;
  for (const PlyElement& element : ply.elements) {
    // Every element takes at least one byte, so larger counts mean a truncated
    // file (and must not drive allocations).
    PINA_INPUT_CHECK(
        static_cast<uint64_t>(element.count) <= data.size() - ply.data_offset,
        path,
        ": truncated PLY data (header declares ",
        element.count,
        " ",
        element.name,
        " elements)");
    if (element.name == "vertex") {
      PINA_INPUT_CHECK(!has_vertex, path, ": more than one PLY vertex element");
      has_vertex = true;
      // Slot of each property in the per-vertex value array, -1 when not used.
      const char* kNames[] = {"x",
                              "y",
                              "z",
                              "nx",
                              "ny",
                              "nz",
                              "red",
                              "green",
                              "blue",
                              "confidence"};
      constexpr int kNumSlots = 10;
      std::vector<int> slot(element.properties.size(), -1);
      bool present[kNumSlots] = {};
      PlyType color_type = PlyType::kUint8;
      for (size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        for (int s = 0; s < kNumSlots; ++s) {
          if (property.name == kNames[s] && !property.is_list) {
            slot[p] = s;
            present[s] = true;
            if (s == 6) color_type = property.type;
          }
        }
      }
      PINA_INPUT_CHECK(present[0] && present[1] && present[2],
                       path,
                       ": PLY vertex element without x, y and z properties");
      const bool has_normals = present[3] && present[4] && present[5];
      const bool has_colors = present[6] && present[7] && present[8];
      const bool has_confidence = present[9];
      // Division (not a reciprocal product) keeps k / 255 colours exact in
      // round trips.
      const double color_divisor = IsIntegerType(color_type) ? 255.0 : 1.0;
      contents.points.resize(element.count);
      if (has_normals) contents.normals.resize(element.count);
      if (has_colors) contents.colors.resize(element.count);
      if (has_confidence) contents.confidence.resize(element.count);
      double values[kNumSlots] = {};
      for (int64_t i = 0; i < element.count; ++i) {
        for (size_t p = 0; p < element.properties.size(); ++p) {
          const PlyProperty& property = element.properties[p];
          if (property.is_list) {
            const int64_t n =
                static_cast<int64_t>(reader.Read(property.count_type));
            PINA_INPUT_CHECK(n >= 0, path, ": negative PLY list length");
            for (int64_t k = 0; k < n; ++k) reader.Read(property.type);
            continue;
          }
          const double value = reader.Read(property.type);
          if (slot[p] >= 0) values[slot[p]] = value;
        }
        contents.points[i] = Eigen::Vector3d(values[0], values[1], values[2]);
        PINA_INPUT_CHECK(contents.points[i].allFinite(),
                         path,
                         ": vertex ",
                         i,
                         " has a non-finite coordinate");
        if (has_normals)
          contents.normals[i] =
              Eigen::Vector3d(values[3], values[4], values[5]);
        if (has_colors) {
          contents.colors[i] =
              (Eigen::Vector3d(values[6], values[7], values[8]) / color_divisor)
                  .cast<float>();
        }
        if (has_confidence)
          contents.confidence[i] = static_cast<float>(values[9]);
      }
    } else if (element.name == "face") {
      int list_index = -1;
      for (size_t p = 0; p < element.properties.size(); ++p) {
        const PlyProperty& property = element.properties[p];
        if (property.is_list && (property.name == "vertex_indices" ||
                                 property.name == "vertex_index")) {
          list_index = static_cast<int>(p);
        }
      }
      PINA_INPUT_CHECK(list_index >= 0,
                       path,
                       ": PLY face element without a vertex_indices list");
      PINA_INPUT_CHECK(IsIntegerType(element.properties[list_index].type),
                       path,
                       ": PLY vertex_indices must be integers");
      contents.faces.reserve(element.count);
      std::vector<int64_t> polygon;
      for (int64_t i = 0; i < element.count; ++i) {
        for (size_t p = 0; p < element.properties.size(); ++p) {
          const PlyProperty& property = element.properties[p];
          if (!property.is_list) {
            reader.Read(property.type);
            continue;
          }
          const int64_t n =
              static_cast<int64_t>(reader.Read(property.count_type));
          PINA_INPUT_CHECK(n >= 0, path, ": negative PLY list length");
          if (static_cast<int>(p) != list_index) {
            for (int64_t k = 0; k < n; ++k) reader.Read(property.type);
            continue;
          }
          PINA_INPUT_CHECK(n >= 3,
                           path,
                           ": face ",
                           i,
                           " has ",
                           n,
                           " vertices (expected >= 3)");
          polygon.resize(n);
          for (int64_t k = 0; k < n; ++k) {
            polygon[k] = static_cast<int64_t>(reader.Read(property.type));
          }
          for (int64_t k = 0; k < n; ++k) {
            PINA_INPUT_CHECK(
                polygon[k] >= 0 && polygon[k] < std::numeric_limits<int>::max(),
                path,
                ": face ",
                i,
                " has an invalid vertex index ",
                polygon[k]);
          }
          // Fan triangulation around the first corner.
          for (int64_t k = 1; k + 1 < n; ++k) {
            contents.faces.emplace_back(static_cast<int>(polygon[0]),
                                        static_cast<int>(polygon[k]),
                                        static_cast<int>(polygon[k + 1]));
          }
        }
      }
    } else {
      // Unused element: parse and discard its values.
      for (int64_t i = 0; i < element.count; ++i) {
        for (const PlyProperty& property : element.properties) {
          if (property.is_list) {
            const int64_t n =
                static_cast<int64_t>(reader.Read(property.count_type));
            PINA_INPUT_CHECK(n >= 0, path, ": negative PLY list length");
            for (int64_t k = 0; k < n; ++k) reader.Read(property.type);
          } else {
            reader.Read(property.type);
          }
        }
      }
    }
  }
  PINA_INPUT_CHECK(has_vertex, path, ": PLY file without a vertex element");
  return contents;
}

void CheckFaceIndices(const std::string& path, const TriangleMesh& mesh) {
  for (int f = 0; f < mesh.num_faces(); ++f) {
    for (int k = 0; k < 3; ++k) {
      PINA_INPUT_CHECK(
          mesh.faces[f][k] >= 0 && mesh.faces[f][k] < mesh.num_vertices(),
          path,
          ": face ",
          f,
          " references vertex ",
          mesh.faces[f][k],
          " but the mesh has ",
          mesh.num_vertices(),
          " vertices");
    }
  }
}

TriangleMesh ReadPlyMesh(const std::string& path) {
  PlyContents contents = ReadPly(path);
  TriangleMesh mesh;
  mesh.vertices = std::move(contents.points);
  mesh.vertex_normals = std::move(contents.normals);
  mesh.vertex_colors = std::move(contents.colors);
  mesh.faces = std::move(contents.faces);
  CheckFaceIndices(path, mesh);
  return mesh;
}

// ---------------------------------------------------------------------------------------
// PLY writing.

template <typename T>
void Append(std::string* out, T value) {
  char bytes[sizeof(T)];
  std::memcpy(bytes, &value, sizeof(T));
  out->append(bytes, sizeof(T));
}

void AppendAsciiDouble(std::string* out, double value) {
  char buffer[32];
  std::snprintf(buffer, sizeof(buffer), "%.17g", value);
  out->append(buffer);
}

uint8_t ColorToByte(float value) {
  return static_cast<uint8_t>(
      std::lround(std::clamp(value, 0.0f, 1.0f) * 255.0f));
}

void CheckMeshForWriting(const std::string& path, const TriangleMesh& mesh) {
  PINA_INPUT_CHECK(mesh.vertex_normals.empty() ||
                       mesh.vertex_normals.size() == mesh.vertices.size(),
                   path,
                   ": mesh has ",
                   mesh.vertex_normals.size(),
                   " normals for ",
                   mesh.vertices.size(),
                   " vertices");
  PINA_INPUT_CHECK(mesh.vertex_colors.empty() ||
                       mesh.vertex_colors.size() == mesh.vertices.size(),
                   path,
                   ": mesh has ",
                   mesh.vertex_colors.size(),
                   " colours for ",
                   mesh.vertices.size(),
                   " vertices");
  CheckFaceIndices(path, mesh);
}

// ---------------------------------------------------------------------------------------
// OBJ.

// Parses one "f" corner ("7", "7/2", "7//3", "7/2/3"); returns vertex and
// normal indices (normal -1 when absent), resolved to 0-based.
void ParseObjCorner(const std::string& path,
                    int line_number,
                    const std::string& token,
                    int num_vertices,
                    int num_normals,
                    int* vertex,
                    int* normal) {
  auto resolve = [&](const std::string& text, int count, const char* what) {
    char* end = nullptr;
    errno = 0;
    const long value = std::strtol(text.c_str(), &end, 10);
    PINA_INPUT_CHECK(!text.empty() && end == text.c_str() + text.size() &&
                         errno == 0 && value != 0,
                     path,
                     ":",
                     line_number,
                     ": malformed face corner '",
                     token,
                     "'");
    const long index = value > 0 ? value - 1 : count + value;
    PINA_INPUT_CHECK(index >= 0 && index < count,
                     path,
                     ":",
                     line_number,
                     ": ",
                     what,
                     " index ",
                     value,
                     " out of range (",
                     count,
                     " defined so far)");
    return static_cast<int>(index);
  };
  const size_t slash1 = token.find('/');
  *vertex = resolve(token.substr(0, slash1), num_vertices, "vertex");
  *normal = -1;
  if (slash1 == std::string::npos) return;
  const size_t slash2 = token.find('/', slash1 + 1);
  if (slash2 == std::string::npos) return;
  const std::string normal_text = token.substr(slash2 + 1);
  if (!normal_text.empty())
    *normal = resolve(normal_text, num_normals, "normal");
}

TriangleMesh ReadObjMesh(const std::string& path) {
  const std::string data = ReadFileToString(path);
  TriangleMesh mesh;
  std::vector<Eigen::Vector3d> normals;
  bool normals_match_vertices = true;
  bool any_normal_reference = false;
  bool all_vertices_colored = true;
  std::vector<Eigen::Vector3f> colors;
  std::istringstream stream(data);
  std::string line;
  int line_number = 0;
  std::vector<int> polygon;
  while (std::getline(stream, line)) {
    ++line_number;
    const size_t hash = line.find('#');
    if (hash != std::string::npos) line.resize(hash);
    std::istringstream tokens(line);
    std::string keyword;
    if (!(tokens >> keyword)) continue;
    if (keyword == "v") {
      std::vector<double> values;
      std::string token;
      while (tokens >> token) {
        char* end = nullptr;
        const double value = std::strtod(token.c_str(), &end);
        PINA_INPUT_CHECK(end == token.c_str() + token.size(),
                         path,
                         ":",
                         line_number,
                         ": malformed vertex value '",
                         token,
                         "'");
        values.push_back(value);
      }
      PINA_INPUT_CHECK(
          values.size() == 3 || values.size() == 4 || values.size() == 6,
          path,
          ":",
          line_number,
          ": expected 'v x y z [w | r g b]', got ",
          values.size(),
          " values");
      const Eigen::Vector3d v(values[0], values[1], values[2]);
      PINA_INPUT_CHECK(
          v.allFinite(), path, ":", line_number, ": non-finite vertex");
      mesh.vertices.push_back(v);
      if (values.size() == 6) {
        colors.emplace_back(values[3], values[4], values[5]);
      } else {
        all_vertices_colored = false;
        colors.emplace_back(0, 0, 0);
      }
    } else if (keyword == "vn") {
      Eigen::Vector3d n;
      tokens >> n.x() >> n.y() >> n.z();
      PINA_INPUT_CHECK(
          !tokens.fail(), path, ":", line_number, ": malformed normal");
      normals.push_back(n);
    } else if (keyword == "f") {
      polygon.clear();
      std::string token;
      while (tokens >> token) {
        int vertex = 0, normal = 0;
        ParseObjCorner(path,
                       line_number,
                       token,
                       mesh.num_vertices(),
                       static_cast<int>(normals.size()),
                       &vertex,
                       &normal);
        if (normal >= 0) {
          any_normal_reference = true;
          if (normal != vertex) normals_match_vertices = false;
        } else {
          normals_match_vertices = false;
        }
        polygon.push_back(vertex);
      }
      PINA_INPUT_CHECK(polygon.size() >= 3,
                       path,
                       ":",
                       line_number,
                       ": face with ",
                       polygon.size(),
                       " corners (expected >= 3)");
      for (size_t k = 1; k + 1 < polygon.size(); ++k) {
        mesh.faces.emplace_back(polygon[0], polygon[k], polygon[k + 1]);
      }
    }
    // Other statements (vt, o, g, s, usemtl, mtllib, l, ...) carry nothing we
    // store.
  }
  if (any_normal_reference && normals_match_vertices &&
      normals.size() == mesh.vertices.size()) {
    mesh.vertex_normals = std::move(normals);
  }
  if (all_vertices_colored && !mesh.vertices.empty())
    mesh.vertex_colors = std::move(colors);
  return mesh;
}

void WriteObjMesh(const std::string& path, const TriangleMesh& mesh) {
  CheckMeshForWriting(path, mesh);
  std::string out = "# pina_ceres\n";
  const bool has_normals = !mesh.vertex_normals.empty();
  const bool has_colors = !mesh.vertex_colors.empty();
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    out += "v";
    for (int k = 0; k < 3; ++k) {
      out += ' ';
      AppendAsciiDouble(&out, mesh.vertices[i][k]);
    }
    if (has_colors) {
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendAsciiDouble(&out, mesh.vertex_colors[i][k]);
      }
    }
    out += '\n';
  }
  if (has_normals) {
    for (const Eigen::Vector3d& n : mesh.vertex_normals) {
      out += "vn";
      for (int k = 0; k < 3; ++k) {
        out += ' ';
        AppendAsciiDouble(&out, n[k]);
      }
      out += '\n';
    }
  }
  for (const Eigen::Vector3i& face : mesh.faces) {
    out += "f";
    for (int k = 0; k < 3; ++k) {
      const std::string index = std::to_string(face[k] + 1);
      out += ' ';
      out += index;
      if (has_normals) out += "//" + index;
    }
    out += '\n';
  }
  WriteStringAtomically(path, out);
}

}  // namespace

TriangleMesh ReadMesh(const std::string& path) {
  RequireFile(path, "mesh");
  const std::string extension = Extension(path);
  if (extension == ".ply") return ReadPlyMesh(path);
  if (extension == ".obj") return ReadObjMesh(path);
  throw InputError(
      StrCat(path, ": unknown mesh extension (expected .ply or .obj)"));
}

void WriteMesh(const std::string& path, const TriangleMesh& mesh) {
  const std::string extension = Extension(path);
  if (extension == ".ply") {
    WritePlyMesh(path, mesh, /*binary=*/true);
  } else if (extension == ".obj") {
    WriteObjMesh(path, mesh);
  } else {
    throw InputError(
        StrCat(path, ": unknown mesh extension (expected .ply or .obj)"));
  }
}

void WritePlyMesh(const std::string& path,
                  const TriangleMesh& mesh,
                  bool binary) {
  CheckMeshForWriting(path, mesh);
  const bool has_normals = !mesh.vertex_normals.empty();
  const bool has_colors = !mesh.vertex_colors.empty();
  std::string out =
      StrCat("ply\nformat ",
             binary ? "binary_little_endian" : "ascii",
             " 1.0\ncomment pina_ceres\nelement vertex ",
             mesh.num_vertices(),
             "\nproperty double x\nproperty double y\nproperty double z\n");
  if (has_normals)
    out += "property double nx\nproperty double ny\nproperty double nz\n";
  if (has_colors)
    out += "property uchar red\nproperty uchar green\nproperty uchar blue\n";
  out += StrCat("element face ",
                mesh.num_faces(),
                "\nproperty list uchar int vertex_indices\nend_header\n");
  for (int i = 0; i < mesh.num_vertices(); ++i) {
    if (binary) {
      for (int k = 0; k < 3; ++k) Append<double>(&out, mesh.vertices[i][k]);
      if (has_normals) {
        for (int k = 0; k < 3; ++k)
          Append<double>(&out, mesh.vertex_normals[i][k]);
      }
      if (has_colors) {
        for (int k = 0; k < 3; ++k)
          Append<uint8_t>(&out, ColorToByte(mesh.vertex_colors[i][k]));
      }
    } else {
      for (int k = 0; k < 3; ++k) {
        if (k > 0) out += ' ';
        AppendAsciiDouble(&out, mesh.vertices[i][k]);
      }
      if (has_normals) {
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          AppendAsciiDouble(&out, mesh.vertex_normals[i][k]);
        }
      }
      if (has_colors) {
        for (int k = 0; k < 3; ++k) {
          out += ' ';
          out += std::to_string(ColorToByte(mesh.vertex_colors[i][k]));
        }
      }
      out += '\n';
    }
  }
  for (const Eigen::Vector3i& face : mesh.faces) {
    if (binary) {
      Append<uint8_t>(&out, 3);
      for (int k = 0; k < 3; ++k) Append<int32_t>(&out, face[k]);
    } else {
      out += StrCat("3 ", face[0], ' ', face[1], ' ', face[2], '\n');
    }
  }
  WriteStringAtomically(path, out);
}

void WritePointCloudPly(const std::string& path,
                        const std::vector<Eigen::Vector3d>& points,
                        const std::vector<Eigen::Vector3d>& normals,
                        const std::vector<float>& confidence) {
  PINA_INPUT_CHECK(normals.empty() || normals.size() == points.size(),
                   path,
                   ": ",
                   normals.size(),
                   " normals for ",
                   points.size(),
                   " points");
  PINA_INPUT_CHECK(confidence.empty() || confidence.size() == points.size(),
                   path,
                   ": ",
                   confidence.size(),
                   " confidence values for ",
                   points.size(),
                   " points");
  std::string out =
      StrCat("ply\nformat binary_little_endian 1.0\ncomment pina_ceres\n",
             "element vertex ",
             points.size(),
             "\nproperty double x\nproperty double y\nproperty double z\n");
  if (!normals.empty())
    out += "property double nx\nproperty double ny\nproperty double nz\n";
  if (!confidence.empty()) out += "property float confidence\n";
  out += "end_header\n";
  out.reserve(out.size() + points.size() * (48 + 4));
  for (size_t i = 0; i < points.size(); ++i) {
    for (int k = 0; k < 3; ++k) Append<double>(&out, points[i][k]);
    if (!normals.empty()) {
      for (int k = 0; k < 3; ++k) Append<double>(&out, normals[i][k]);
    }
    if (!confidence.empty()) Append<float>(&out, confidence[i]);
  }
  WriteStringAtomically(path, out);
}

void ReadPointCloudPly(const std::string& path,
                       std::vector<Eigen::Vector3d>* points,
                       std::vector<Eigen::Vector3d>* normals,
                       std::vector<float>* confidence) {
  CHECK(points != nullptr);
  RequireFile(path, "point cloud");
  PlyContents contents = ReadPly(path);
  *points = std::move(contents.points);
  if (normals != nullptr) *normals = std::move(contents.normals);
  if (confidence != nullptr) *confidence = std::move(contents.confidence);
}

}  // namespace pina
