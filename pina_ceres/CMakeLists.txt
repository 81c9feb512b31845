# The pina_ceres library, one shared library per module. Bottom to top (a module uses only
# those listed before it):
#   util -> field (networks) -> io -> geometry -> body -> data -> deform -> synth -> init -> eval
# cost_functions/ (top level) builds on them, and fit (training, avatars) on
# cost_functions. pina_ceres::pina_ceres links them all.
add_subdirectory(util)
add_subdirectory(field)
add_subdirectory(io)
add_subdirectory(geometry)
add_subdirectory(body)
add_subdirectory(data)
add_subdirectory(deform)
add_subdirectory(synth)
add_subdirectory(init)  # Pose initialisation (issue 5); uses cost_functions/pose_residuals.
add_subdirectory(eval)  # Metrics and the scenario benchmark (issue 4).
add_subdirectory(fit)  # Uses cost_functions/ (top level) for its terms.

add_library(pina_ceres INTERFACE)
add_library(pina_ceres::pina_ceres ALIAS pina_ceres)
install(TARGETS pina_ceres EXPORT pina_ceresTargets)

# Headers keep their in-tree paths: #include "pina_ceres/body/body_model.h".
install(DIRECTORY ${PROJECT_SOURCE_DIR}/pina_ceres ${PROJECT_SOURCE_DIR}/cost_functions
  DESTINATION ${CMAKE_INSTALL_INCLUDEDIR}/pina
  FILES_MATCHING PATTERN "*.h" PATTERN "*_test*" EXCLUDE)
