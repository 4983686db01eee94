file(GLOB AXISID_APP_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/axisid/*.cpp)
add_executable(axisid ${AXISID_APP_SOURCES})
target_link_libraries(axisid PRIVATE axisid::ident axisid::axis axisid_warnings CLI11::CLI11
                      nlohmann_json::nlohmann_json fmt::fmt)
target_compile_definitions(axisid PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
install(TARGETS axisid RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})

if(AXISID_BUILD_BENCH)
  find_package(benchmark REQUIRED)
  file(GLOB AXISID_BENCH_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/bench/*.cpp)
  add_executable(axisid-bench ${AXISID_BENCH_SOURCES})
  target_link_libraries(axisid-bench PRIVATE axisid::ident axisid::axis axisid_warnings
                        benchmark::benchmark benchmark::benchmark_main)
  target_compile_definitions(axisid-bench PRIVATE AXISID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             AXISID_SHARED_DIR="${AXISID_SHARED_DIR}")
  set_target_properties(axisid-bench PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR})
endif()
