# A consumer of the installed axisid package (tests/package/run.sh).
cmake_minimum_required(VERSION 3.25)
project(axisid_find_package_consumer LANGUAGES CXX)
find_package(axisid 0.1 CONFIG REQUIRED)
add_executable(consumer ../consumer.cpp)
target_link_libraries(consumer PRIVATE axisid::report)
