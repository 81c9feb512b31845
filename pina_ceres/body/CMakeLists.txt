pina_add_module(body
  DEPS pina_ceres_geometry pina_ceres_io Ceres::ceres)
