pina_add_module(io
  DEPS pina_util
  PRIVATE_DEPS ZLIB::ZLIB)
