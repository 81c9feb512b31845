# PINA's loss terms as ResidualTerms (Ceres residual blocks and the training
# objective). The tests of the deformed terms on a fitted skinning network fit
# it with fit/term_objective (hence the test dependency on fit).
pina_add_module(cost_functions
  DEPS pina_ceres_data pina_ceres_deform pina_ceres_field Ceres::ceres
  TEST_DEPS pina_ceres_fit)
