# Command-line tools. Each tools/NAME.cc becomes the executable NAME.
file(GLOB tool_sources CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/pina_*.cc)
foreach(tool_source ${tool_sources})
  get_filename_component(tool ${tool_source} NAME_WE)
  add_executable(${tool} ${tool_source})
  target_link_libraries(${tool} PRIVATE pina_ceres)
  pina_project_warnings(${tool})
  set_target_properties(${tool} PROPERTIES INSTALL_RPATH "$ORIGIN/../${CMAKE_INSTALL_LIBDIR}")
  install(TARGETS ${tool} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endforeach()

# Flags some of the tools share, defined once and compiled into those tools
# only (flags defined in pina_ceres would be registered by every tool): the
# MISE flags (mise_flags.h) of pina_fit, pina_animate and pina_export.
add_library(pina_tool_mise_flags OBJECT mise_flags.cc)
target_link_libraries(pina_tool_mise_flags PUBLIC pina_ceres)
pina_project_warnings(pina_tool_mise_flags)
foreach(tool pina_fit pina_animate pina_export)
  target_link_libraries(${tool} PRIVATE pina_tool_mise_flags)
endforeach()
