# axisid::ident: data sets and log I/O, estimation, metrics, validation (computations only: the
# figures and HTML pages are in libreport, axisid::report).
add_library(axisid_ident
  src/compare.cpp
  src/dataset.cpp
  src/filtering.cpp
  src/fit.cpp
  src/initial_guess.cpp
  src/initial_state.cpp
  src/lm_backend.cpp
  src/log_csv.cpp
  src/log_io.cpp
  src/log_mat.cpp
  src/metrics.cpp
  src/nlopt_backend.cpp
  src/residual_analysis.cpp
  src/synthetic.cpp
  src/validation.cpp
  src/version.cpp)
add_library(axisid::ident ALIAS axisid_ident)
target_include_directories(axisid_ident PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(axisid_ident PUBLIC cxx_std_20)
target_link_libraries(axisid_ident
  PUBLIC axisid::axis Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:axisid_warnings> NLopt::nlopt nlohmann_json::nlohmann_json fmt::fmt)
# zlib, libdeflate, Ceres and libmatio: Debian's archives in this project's executables (AXISID_STATIC_SMALL,
# AXISID_STATIC_CERES, AXISID_STATIC_MATIO; see the top-level CMakeLists.txt), the shared
# libraries as Debian's packages describe them for everything else.
axisid_link_static_in_programs(axisid_ident AXISID_STATIC_SMALL axisid_zlib_static ZLIB::ZLIB)
axisid_link_static_in_programs(axisid_ident AXISID_STATIC_SMALL axisid_deflate_static
                               PkgConfig::DEFLATE)
axisid_link_static_in_programs(axisid_ident AXISID_STATIC_CERES axisid_ceres_static Ceres::ceres)
axisid_link_static_in_programs(axisid_ident AXISID_STATIC_MATIO axisid_matio_static
                               PkgConfig::MATIO PkgConfig::HDF5)
# The .mat reader calls libhdf5 itself (docs/reliability.md): its headers, and the same libhdf5
# as libmatio's (the static archive in the programs, above).
target_include_directories(axisid_ident PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(axisid_ident PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid_ident PROPERTIES OUTPUT_NAME axisid-ident POSITION_INDEPENDENT_CODE ON
                      EXPORT_NAME ident)
if(AXISID_INSTALL)
  install(DIRECTORY include/axisid DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
