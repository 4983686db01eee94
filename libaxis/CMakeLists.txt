file(GLOB_RECURSE AXISID_AXIS_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(axisid_axis ${AXISID_AXIS_SOURCES})
add_library(axisid::axis ALIAS axisid_axis)
target_include_directories(axisid_axis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(axisid_axis
  PUBLIC Eigen3::Eigen
  PRIVATE axisid_warnings SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared
          Boost::headers nlohmann_json::nlohmann_json fmt::fmt OpenSSL::Crypto)
target_compile_definitions(axisid_axis PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid_axis PROPERTIES OUTPUT_NAME axisid-axis POSITION_INDEPENDENT_CODE ON)
