pina_add_module(geometry
  DEPS pina_ceres_io)
