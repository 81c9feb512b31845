pina_module_sources(sources)
set(PINA_util_SOURCES ${sources} PARENT_SCOPE)
pina_module_tests(util)
