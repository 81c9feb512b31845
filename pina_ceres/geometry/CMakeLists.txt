pina_module_sources(sources)
set(PINA_geometry_SOURCES ${sources} PARENT_SCOPE)
pina_module_tests(geometry)
