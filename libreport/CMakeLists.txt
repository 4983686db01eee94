# axisid::report: figures (gnuplot), HTML pages, and the validation and comparison reports.
# The rule (docs/dependencies.md, "Layering"): libident computes, libreport draws and writes
# pages. libreport depends on libident and libaxis, never the other way round.
add_library(axisid_report
  src/compare_report.cpp
  src/plot.cpp
  src/report.cpp
  src/validation_report.cpp)
add_library(axisid::report ALIAS axisid_report)
target_include_directories(axisid_report PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(axisid_report PUBLIC cxx_std_20)
# Public headers name libident's types (CorrelationResult, ChannelMetrics, ValidationResult,
# ModelComparison) and libaxis's; the validation and comparison pages call libident.
target_link_libraries(axisid_report
  PUBLIC axisid::ident axisid::axis Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:axisid_warnings> fmt::fmt)
set_target_properties(axisid_report PROPERTIES OUTPUT_NAME axisid-report
                      POSITION_INDEPENDENT_CODE ON EXPORT_NAME report)
if(AXISID_INSTALL)
  install(DIRECTORY include/axisid DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
