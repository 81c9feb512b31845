pina_add_module(synth
  DEPS pina_ceres_body pina_ceres_geometry pina_ceres_io)
