// A tiny avatar file for the tools' end-to-end tests (pina_animate,
// pina_export): small networks, a shape network initialised to a sphere of
// radius 0.4 about the canonical origin, an untrained skinning network; with
// `colored`, a colour mesh on that sphere, red above the canonical origin and
// blue below.
#ifndef PINA_CERES_TESTS_TINY_AVATAR_H_
#define PINA_CERES_TESTS_TINY_AVATAR_H_

#include <string>

#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/geometry/triangle_mesh.h"

namespace pina {

inline void WriteTinyAvatar(const std::string& path, bool colored = false) {
  Avatar avatar;
  avatar.shape_options.hidden_widths = {16, 16};
  avatar.shape_options.skip_layers = {};
  avatar.shape_options.num_frequencies = 1;
  avatar.skinning_options.hidden_widths = {16};
  const ShapeNetwork shape(avatar.shape_options);
  avatar.shape_parameters.resize(shape.num_parameters());
  shape.InitializeGeometric(0.4,
                            1,
                            avatar.shape_parameters.data(),
                            /*spherical_quadrature=*/true);
  const SkinningNetwork skinning(avatar.skinning_options);
  avatar.skinning_parameters.resize(skinning.num_parameters());
  skinning.Initialize(1, avatar.skinning_parameters.data());
  if (colored) {
    avatar.color_mesh = MakeIcosphere(Eigen::Vector3d::Zero(), 0.4, 3);
    for (const Eigen::Vector3d& p : avatar.color_mesh.vertices) {
      avatar.color_mesh.vertex_colors.push_back(
          p.y() > 0 ? Eigen::Vector3f(0.9f, 0.1f, 0.1f)
                    : Eigen::Vector3f(0.1f, 0.1f, 0.9f));
    }
  }
  WriteAvatar(path, avatar);
}

}  // namespace pina

#endif  // PINA_CERES_TESTS_TINY_AVATAR_H_
