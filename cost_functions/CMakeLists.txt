pina_add_module(cost_functions
  DEPS pina_ceres_data Ceres::ceres)
