file(GLOB_RECURSE AXISID_IDENT_SOURCES CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/src/*.cpp)
add_library(axisid_ident ${AXISID_IDENT_SOURCES})
add_library(axisid::ident ALIAS axisid_ident)
target_include_directories(axisid_ident PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(axisid_ident
  PUBLIC axisid::axis Eigen3::Eigen
  PRIVATE axisid_warnings NLopt::nlopt Ceres::ceres PkgConfig::MATIO ZLIB::ZLIB nlohmann_json::nlohmann_json fmt::fmt)
target_compile_definitions(axisid_ident PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid_ident PROPERTIES OUTPUT_NAME axisid-ident POSITION_INDEPENDENT_CODE ON)
