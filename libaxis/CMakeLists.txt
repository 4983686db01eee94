# axisid::axis: the axis model, model files, simulation, controllers, sensitivities; the wrist.
# Sources are listed explicitly (a new file is added here, not picked up by a glob).
add_library(axisid_axis
  src/json_input.cpp
  src/axis/axis_model.cpp
  src/axis/controllers.cpp
  src/axis/cvode_integrator.cpp
  src/axis/exact_integrator.cpp
  src/axis/file_io.cpp
  src/axis/hybrid_plant.cpp
  src/axis/model_file.cpp
  src/axis/number.cpp
  src/axis/odeint_integrator.cpp
  src/axis/sensitivity.cpp
  src/axis/simulator.cpp
  src/wrist/calibration.cpp
  src/wrist/closed_loop_simulation.cpp
  src/wrist/geometry.cpp
  src/wrist/inverse_kinematics.cpp
  src/wrist/kinematics.cpp
  src/wrist/orientation_controller.cpp
  src/wrist/pose_prediction.cpp
  src/wrist/scenario.cpp
  src/wrist/tolerance.cpp
  src/wrist/workspace.cpp)
add_library(axisid::axis ALIAS axisid_axis)
target_include_directories(axisid_axis PUBLIC
  $<BUILD_INTERFACE:${CMAKE_CURRENT_SOURCE_DIR}/include>
  $<INSTALL_INTERFACE:${CMAKE_INSTALL_INCLUDEDIR}>
  PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
# The public headers use C++20 (std::span, designated initialisers, <=>): a PUBLIC requirement.
target_compile_features(axisid_axis PUBLIC cxx_std_20)
target_link_libraries(axisid_axis
  PUBLIC Eigen3::Eigen
  PRIVATE $<BUILD_INTERFACE:axisid_warnings> Boost::headers nlohmann_json::nlohmann_json fmt::fmt)
# SUNDIALS and Nettle: their archives in this project's executables (AXISID_STATIC_SMALL, see the
# top-level CMakeLists.txt), the shared libraries for everything else.
axisid_link_static_in_programs(axisid_axis AXISID_STATIC_SMALL axisid_sundials_static
                               SUNDIALS::cvode_shared SUNDIALS::nvecserial_shared)
axisid_link_static_in_programs(axisid_axis AXISID_STATIC_SMALL axisid_nettle_static
                               PkgConfig::NETTLE)
target_compile_definitions(axisid_axis PRIVATE AXISID_VERSION="${PROJECT_VERSION}")
set_target_properties(axisid_axis PROPERTIES OUTPUT_NAME axisid-axis POSITION_INDEPENDENT_CODE ON
                      EXPORT_NAME axis)
if(AXISID_INSTALL)
  install(DIRECTORY include/axisid DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
endif()
