pina_add_module(io
  DEPS pina_ceres_util
  PRIVATE_DEPS ZLIB::ZLIB ${OpenCV_LIBS}
  PRIVATE_INCLUDES ${OpenCV_INCLUDE_DIRS})
