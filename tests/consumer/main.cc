// Uses the installed pina_ceres the way a Ceres user would: include, link, run.
#include <cstdio>

#include "pina_ceres/body/skeleton.h"
#include "pina_ceres/util/file.h"

int main() {
  const pina::PoseVector pose = pina::DaPose();
  std::printf("consumer: %d joints, root '%s', left hip z %.4f, %s\n",
              pina::kNumJoints,
              pina::kJointNames[0],
              pose[5],
              pina::JoinPath("a", "b").c_str());
  return pose[5] > 0.5 ? 0 : 1;
}
