# tinygltf (the .glb writer of gltf_export.cc) is private: users of the
# installed package need not have it. The tests read the files back with it;
# the skinning prior's test fits a synthetic skirt (synth).
pina_add_module(fit
  DEPS pina_ceres_cost_functions pina_ceres_field Ceres::ceres
  PRIVATE_DEPS ${OpenCV_LIBS} TinyGLTF::TinyGLTF
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS}
  TEST_DEPS TinyGLTF::TinyGLTF pina_ceres_synth pina_ceres_eval)
