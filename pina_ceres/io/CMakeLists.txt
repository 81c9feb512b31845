pina_module_sources(sources)
set(PINA_io_SOURCES ${sources} PARENT_SCOPE)
pina_module_tests(io)
