pina_add_module(fit DEPS pina_ceres_cost_functions Ceres::ceres)
