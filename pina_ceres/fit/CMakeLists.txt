pina_add_module(fit
  DEPS pina_ceres_cost_functions pina_ceres_field Ceres::ceres
  PRIVATE_DEPS ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
