pina_module_sources(sources)
set(PINA_body_SOURCES ${sources} PARENT_SCOPE)
pina_module_tests(body)
