pina_add_module(cost_functions
  DEPS pina_ceres_data pina_ceres_deform pina_ceres_field Ceres::ceres)
