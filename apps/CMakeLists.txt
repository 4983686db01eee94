add_executable(axisid
  axisid/app_support.cpp axisid/compare_command.cpp axisid/fit_command.cpp axisid/fit_report.cpp
  axisid/generate_command.cpp axisid/main.cpp axisid/replay_options.cpp
  axisid/simulate_command.cpp axisid/validate_command.cpp
  axisid/wrist_calibrate_command.cpp axisid/wrist_command.cpp axisid/wrist_errormap_command.cpp
  axisid/wrist_simulate_command.cpp axisid/wrist_workspace_command.cpp)
target_link_libraries(axisid PRIVATE axisid::report axisid::ident axisid::axis axisid_warnings CLI11::CLI11
                      nlohmann_json::nlohmann_json fmt::fmt)
target_compile_definitions(axisid PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
if(AXISID_INSTALL)
  install(TARGETS axisid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
endif()

if(AXISID_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  add_executable(axisid-bench bench/closed_loop_bench.cpp bench/emps_simulate_bench.cpp
                 bench/fit_bench.cpp bench/simulate_bench.cpp bench/wrist_bench.cpp)
  target_link_libraries(axisid-bench PRIVATE axisid::ident axisid::axis axisid_warnings
                        benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(axisid-bench PRIVATE AXISID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             AXISID_SHARED_DIR="${AXISID_SHARED_DIR}")
  set_target_properties(axisid-bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()

if(AXISID_BUILD_PYTHON)
  add_subdirectory(python)
endif()

# The readers' time and memory against the input size (docs/reliability.md, "Budgets").
if(AXISID_BUILD_BENCH)
  add_executable(axisid-bench-readers bench/reader_bench.cpp)
  target_link_libraries(axisid-bench-readers PRIVATE axisid::ident axisid::axis axisid_warnings)
  target_compile_definitions(axisid-bench-readers PRIVATE AXISID_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
  set_target_properties(axisid-bench-readers PROPERTIES
                        RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
