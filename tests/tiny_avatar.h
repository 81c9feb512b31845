// A tiny avatar file for the tools' end-to-end tests (pina_animate,
// pina_export): small networks, a shape network initialised to a sphere of
// radius 0.4 about the canonical origin, an untrained skinning network.
#ifndef PINA_CERES_TESTS_TINY_AVATAR_H_
#define PINA_CERES_TESTS_TINY_AVATAR_H_

#include <string>

#include "pina_ceres/field/shape_network.h"
#include "pina_ceres/field/skinning_network.h"
#include "pina_ceres/fit/avatar.h"

namespace pina {

inline void WriteTinyAvatar(const std::string& path) {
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
  WriteAvatar(path, avatar);
}

}  // namespace pina

#endif  // PINA_CERES_TESTS_TINY_AVATAR_H_
