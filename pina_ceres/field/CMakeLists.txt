pina_add_module(field
  DEPS pina_ceres_util)
