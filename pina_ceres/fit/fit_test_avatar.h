// What the stage-2 tests (joint_fit_test, skinning_prior_test) fit: the
// default body and a small avatar pretrained on it (a few seconds), made once
// per test binary.
#ifndef PINA_CERES_FIT_FIT_TEST_AVATAR_H_
#define PINA_CERES_FIT_FIT_TEST_AVATAR_H_

#include "pina_ceres/body/default_body.h"
#include "pina_ceres/fit/avatar.h"
#include "pina_ceres/fit/pretrain.h"

namespace pina {
namespace fit_test {

inline const BodyModel& Body() {
  static const BodyModel* body = new BodyModel(MakeDefaultBody());
  return *body;
}

inline const Avatar& PretrainedAvatar() {
  static const Avatar* avatar = [] {
    Avatar initial;
    initial.shape_options.hidden_widths = {32, 32, 32};
    initial.shape_options.skip_layers = {};
    initial.shape_options.num_frequencies = 4;
    initial.skinning_options.hidden_widths = {32, 32};
    PretrainOptions options;
    options.num_near_surface_points = 1500;
    options.num_uniform_points = 500;
    options.num_skinning_points = 1000;
    options.num_evaluation_points = 500;
    options.max_iterations = 400;
    options.time_limit_seconds = 8.0;
    return new Avatar(PretrainAvatar(Body(), initial, options).avatar);
  }();
  return *avatar;
}

}  // namespace fit_test
}  // namespace pina

#endif  // PINA_CERES_FIT_FIT_TEST_AVATAR_H_
