# Two targets (docs/dependencies.md, "Layering": libident computes, libreport draws and writes
# pages):
# - axisid::figures: figures (gnuplot) and the HTML page builder (plot.cpp, report.cpp), on
#   libaxis alone. What the wrist commands' figures and pages use; its sources and headers
#   include no axisid/ident/ header (ReportLayering.FiguresDoNotUseLibident).
# - axisid::report: the validation and comparison reports, and the figures and tables of
#   libident's results (plot_correlation of a CorrelationResult, add_metrics_table), on
#   axisid::figures and axisid::ident.
# libreport depends on libident and libaxis, never the other way round. Both targets share
# include/axisid/report/.
add_library(axisid_figures
  src/plot.cpp
  src/report.cpp)
add_library(axisid::figures ALIAS axisid_figures)
target_include_directories(axisid_figures PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>)
target_compile_features(axisid_figures PUBLIC cxx_std_20)
# Public headers name Eigen's types; the sources call libaxis (errors, atomic file writes,
# temporary-file cleanup).
target_link_libraries(axisid_figures
  PUBLIC axisid::axis Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:axisid_warnings>)
set_target_properties(axisid_figures PROPERTIES OUTPUT_NAME axisid-figures
                      POSITION_INDEPENDENT_CODE ON EXPORT_NAME figures)

add_library(axisid_report
  src/compare_report.cpp
  src/validation_report.cpp)
add_library(axisid::report ALIAS axisid_report)
target_include_directories(axisid_report PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_compile_features(axisid_report PUBLIC cxx_std_20)
# Public headers name libident's types (CorrelationResult, ChannelMetrics, ValidationResult,
# ModelComparison) and the figures'; the validation and comparison pages call libident.
target_link_libraries(axisid_report
  PUBLIC axisid::figures axisid::ident axisid::axis Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:axisid_warnings> fmt::fmt)
set_target_properties(axisid_report PROPERTIES OUTPUT_NAME axisid-report
                      POSITION_INDEPENDENT_CODE ON EXPORT_NAME report)
if(AXISID_INSTALL)
  install(DIRECTORY include/axisid DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
