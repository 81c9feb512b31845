pina_add_module(cost_functions
  DEPS pina_data Ceres::ceres)
