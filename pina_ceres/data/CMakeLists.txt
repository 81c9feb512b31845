pina_module_sources(sources)
set(PINA_data_SOURCES ${sources} PARENT_SCOPE)
pina_module_tests(data)
