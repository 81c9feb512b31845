pina_add_module(util
  DEPS Eigen3::Eigen glog::glog gflags OpenMP::OpenMP_CXX)
