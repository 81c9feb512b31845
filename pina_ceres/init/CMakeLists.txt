# Pose initialisation (pina_init): the body model fitted to every depth frame with Ceres
# (point-to-surface, visible body-to-observation, silhouette, OpenPose keypoints, pose and
# shape priors, temporal smoothness, one shared shape). The tests render their sequences
# with synth.
pina_add_module(init
  DEPS pina_ceres_body pina_ceres_data pina_ceres_geometry pina_ceres_io
       pina_ceres_cost_functions Ceres::ceres
  PRIVATE_DEPS ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS}
  TEST_DEPS pina_ceres_synth)
