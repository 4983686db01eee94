# A consumer of the installed axisid package (tests/package/run.sh).
cmake_minimum_required(VERSION 3.25)
project(axisid_find_package_consumer LANGUAGES CXX)
find_package(axisid 0.1 CONFIG REQUIRED)
add_executable(consumer ../consumer.cpp)
target_link_libraries(consumer PRIVATE axisid::report)
# The figures and pages alone: axisid::figures must link without libident.
add_executable(figures_consumer ../figures_consumer.cpp)
target_link_libraries(figures_consumer PRIVATE axisid::figures)
get_target_property(figures_links axisid::figures INTERFACE_LINK_LIBRARIES)
if(figures_links MATCHES "ident|report")
  message(FATAL_ERROR "axisid::figures brings libident or axisid::report: ${figures_links}")
endif()
