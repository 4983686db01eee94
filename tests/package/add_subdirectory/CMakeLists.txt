# A consumer that builds axisid from its source tree (tests/package/run.sh). It sets no C++
# standard of its own: axisid's PUBLIC C++20 requirement must reach it. axisid's tests and
# benchmarks are off because axisid is not the top-level project.
cmake_minimum_required(VERSION 3.25)
project(axisid_add_subdirectory_consumer LANGUAGES CXX)
add_subdirectory(${AXISID_SOURCE_DIR} axisid)
if(TARGET axisid_axis_tests OR TARGET axisid-bench)
  message(FATAL_ERROR "axisid's tests or benchmarks are built in a consumer's tree")
endif()
add_executable(consumer ../consumer.cpp)
target_link_libraries(consumer PRIVATE axisid::report)
# The figures and pages alone: axisid::figures must link without libident.
add_executable(figures_consumer ../figures_consumer.cpp)
target_link_libraries(figures_consumer PRIVATE axisid::figures)
get_target_property(figures_links axisid::figures INTERFACE_LINK_LIBRARIES)
if(figures_links MATCHES "ident|report")
  message(FATAL_ERROR "axisid::figures brings libident or axisid::report: ${figures_links}")
endif()
