# Sources here are compiled into the pina_ceres library (see pina_ceres/CMakeLists.txt).
pina_module_tests(cost_functions)
