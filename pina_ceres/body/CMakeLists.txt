pina_add_module(body
  DEPS pina_geometry Ceres::ceres)
