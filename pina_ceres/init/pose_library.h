// A small built-in library of typical body poses (joints 1..23, zero global
// orientation) that pose initialisation tries as starts when tracking from
// the neighbouring frames fails: a frame of a fast or unusual motion (a deep
// squat, raised arms) is far from both the previous frame and the natural
// pose, and a short fit from the nearest library pose finds it.
//
// Poses (names of PoseLibrary()): natural (NaturalPose(), arms lowered 60
// degrees), t_pose, arms_raised, arms_forward, squat, squat_arms_raised,
// lunge_left, lunge_right, sitting. Conventions as body/motion.h: hip
// flexion (thigh forward) is a negative rotation about x, knee flexion a
// positive one, the left arm points along +x in the rest pose. Every pose
// lies within the joint limits of init/pose_prior.h.
#ifndef PINA_CERES_INIT_POSE_LIBRARY_H_
#define PINA_CERES_INIT_POSE_LIBRARY_H_

#include <string>
#include <vector>

#include "pina_ceres/body/skeleton.h"

namespace pina {

struct LibraryPose {
  std::string name;
  PoseVector pose;  // Joint 0 (global orientation) is zero.
};

const std::vector<LibraryPose>& PoseLibrary();

}  // namespace pina

#endif  // PINA_CERES_INIT_POSE_LIBRARY_H_
