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
# zlib: the archive in this project's executables (AXISID_STATIC_SMALL).
if(AXISID_STATIC_SMALL)
  target_link_libraries(axisid_ident PRIVATE
    "$<BUILD_INTERFACE:$<IF:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>,axisid_zlib_static,ZLIB::ZLIB>>"
    "$<INSTALL_INTERFACE:ZLIB::ZLIB>")
else()
  target_link_libraries(axisid_ident PRIVATE ZLIB::ZLIB)
endif()
# Ceres: its chain static in this project's executables (AXISID_STATIC_CERES, see the top-level
# CMakeLists.txt), as Debian's package describes it for everything else.
if(AXISID_STATIC_CERES)
  target_link_libraries(axisid_ident PRIVATE
    "$<BUILD_INTERFACE:$<IF:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>,axisid_ceres_static,Ceres::ceres>>"
    "$<INSTALL_INTERFACE:Ceres::ceres>")
else()
  target_link_libraries(axisid_ident PRIVATE Ceres::ceres)
endif()
# libmatio: the static archives for this project's executables (AXISID_STATIC_MATIO, see the
# top-level CMakeLists.txt), the shared library for everything else and for the installed package
# (TYPE is the linking target's: this is evaluated where axisid::ident is linked).
if(AXISID_STATIC_MATIO)
  target_link_libraries(axisid_ident PRIVATE
    "$<BUILD_INTERFACE:$<IF:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>,axisid_matio_static,PkgConfig::MATIO>>"
    "$<BUILD_INTERFACE:$<$<NOT:$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>>:PkgConfig::HDF5>>"
    "$<INSTALL_INTERFACE:PkgConfig::MATIO>" "$<INSTALL_INTERFACE:PkgConfig::HDF5>")
else()
  target_link_libraries(axisid_ident PRIVATE PkgConfig::MATIO PkgConfig::HDF5)
endif()
# The .mat reader calls libhdf5 itself (docs/reliability.md): its headers, and the same libhdf5
# as libmatio's (the static archive in the programs, above).
target_include_directories(axisid_ident PRIVATE ${HDF5_INCLUDE_DIRS})
target_compile_definitions(axisid_ident PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid_ident PROPERTIES OUTPUT_NAME axisid-ident POSITION_INDEPENDENT_CODE ON
                      EXPORT_NAME ident)
if(AXISID_INSTALL)
  install(DIRECTORY include/axisid DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
