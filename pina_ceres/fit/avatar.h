// A learned avatar: the shape and skinning networks with their weights, the
// body model they were learned on (a path, or the shipped default body), its
// shape coefficients and the canonical pose, and optionally its colour (a
// coloured canonical mesh, fit/avatar_color.h), saved as one versioned file.
//
// File layout (".avatar"):
//   line 1   "pina_avatar"
//   line 2   a JSON header (one line): format_version, network options and
//            weight counts, body_model, betas, canonical_pose, and with
//            colour "color": {num_vertices, num_faces}
//   rest     the shape network's weights, then the skinning network's, as
//            float64 little endian; with colour then the colour mesh: its
//            vertices (3 float64 each), their colours (3 uint8 each) and its
//            faces (3 int32 each), little endian
// An avatar without colour is written as format version 1 (the layout before
// colour, so such files are unchanged), one with colour as version 2; both
// are read. Reading checks the magic, the version, the header and that the
// file holds exactly the data the header announces; every failure is an
// InputError naming the file.
#ifndef PINA_CERES_FIT_AVATAR_H_
#define PINA_CERES_FIT_AVATAR_H_

#include <Eigen/Core>
#include <string>
#include <vector>

#include "pina_ceres/body/body_model.h"
#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

// The version written for an avatar with colour; one without is version 1.
inline constexpr int kAvatarFormatVersion = 2;

struct Avatar {
  ShapeNetworkOptions shape_options;
  SkinningNetworkOptions skinning_options;
  std::vector<double> shape_parameters;  // ShapeNetwork(shape_options) layout.
  std::vector<double>
      skinning_parameters;  // SkinningNetwork(skinning_options) layout.
  std::string body_model;   // Path of the SMPL .npz; empty = default body.
  Eigen::VectorXd betas;    // Shape coefficients of the subject.
  PoseVector canonical_pose = DaPose();  // The pose of canonical space.
  // Colour: a canonical-space mesh with one colour per vertex (fused from
  // colour frames, fit/avatar_color.h); empty without colour. Colours are
  // stored as 8-bit (exact for multiples of 1/255).
  TriangleMesh color_mesh;

  bool has_color() const { return color_mesh.num_vertices() > 0; }
};

// Atomic write (temporary file, then rename).
void WriteAvatar(const std::string& path, const Avatar& avatar);
Avatar ReadAvatar(const std::string& path);

// Throws InputError naming `avatar_path` unless the avatar can be posed on
// `body` (the body model it was learned on, or one given instead): its
// skinning network has 24 bones and the body has at least its betas.
void CheckAvatarMatchesBody(const Avatar& avatar,
                            const std::string& avatar_path,
                            const BodyModel& body);

// The body model to pose `avatar` (read from `avatar_path`) on: the one at
// `body_model_path`, or when that is empty the avatar's own
// (Avatar::body_model; the default body when that is empty too), checked by
// CheckAvatarMatchesBody.
BodyModel LoadAvatarBodyModel(const Avatar& avatar,
                              const std::string& avatar_path,
                              const std::string& body_model_path);

}  // namespace pina

#endif  // PINA_CERES_FIT_AVATAR_H_
