# libFuzzer harnesses, one per reader (docs/reliability.md, "The fuzz harnesses"). Built only with
# -DAXISID_BUILD_FUZZ=ON and clang:
#   cmake -S . -B build-fuzz -DCMAKE_CXX_COMPILER=clang++ -DAXISID_BUILD_FUZZ=ON \
#         -DAXISID_BUILD_TESTS=OFF -DAXISID_BUILD_BENCH=OFF -DCMAKE_BUILD_TYPE=RelWithDebInfo
#   cmake --build build-fuzz --target fuzz make_mat_seeds
#   build-fuzz/tests/fuzz/fuzz_log_csv -max_total_time=60 <work dir> tests/fuzz/corpus/log_csv
# The readers are instrumented for coverage and built with AddressSanitizer (leaks included)
# and UndefinedBehaviorSanitizer, which abort on the first error, so every finding is a crash
# libFuzzer saves.
if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
  message(FATAL_ERROR "AXISID_BUILD_FUZZ needs clang's libFuzzer: configure with "
                      "-DCMAKE_CXX_COMPILER=clang++ (Debian packages clang, libclang-rt-14-dev)")
endif()

set(AXISID_FUZZ_FLAGS -fsanitize=fuzzer-no-link,address,undefined -fno-sanitize-recover=undefined
    -fno-omit-frame-pointer -g)

# Only the readers' own sources are instrumented and linked (not the whole libraries): the
# readers are what is fuzzed, and this keeps the fuzz build to a few minutes on 2 cores.
# json_input.cpp is the strict JSON reader shared by the model, geometry and scenario readers;
# orientation_controller.cpp and pose_prediction.cpp check the controller options a scenario holds.
set(axis_src ${PROJECT_SOURCE_DIR}/libaxis/src)
set(ident_src ${PROJECT_SOURCE_DIR}/libident/src)
add_library(axisid_fuzz_readers STATIC
  ${axis_src}/axis/model_file.cpp ${axis_src}/axis/axis_model.cpp
  ${axis_src}/axis/controllers.cpp ${axis_src}/axis/file_io.cpp ${axis_src}/axis/number.cpp
  ${axis_src}/wrist/calibration.cpp ${axis_src}/wrist/kinematics.cpp ${axis_src}/wrist/tolerance.cpp
  ${axis_src}/wrist/inverse_kinematics.cpp ${axis_src}/wrist/workspace.cpp
  ${axis_src}/wrist/orientation_controller.cpp ${axis_src}/wrist/pose_prediction.cpp
  ${axis_src}/json_input.cpp ${axis_src}/wrist/geometry.cpp ${axis_src}/wrist/scenario.cpp
  ${ident_src}/log_csv.cpp ${ident_src}/log_io.cpp ${ident_src}/log_mat.cpp
  ${ident_src}/dataset.cpp)
target_include_directories(axisid_fuzz_readers
  PUBLIC ${PROJECT_SOURCE_DIR}/libaxis/include ${PROJECT_SOURCE_DIR}/libident/include
  PRIVATE ${axis_src} ${ident_src})
target_compile_features(axisid_fuzz_readers PUBLIC cxx_std_20)
target_compile_options(axisid_fuzz_readers PRIVATE ${AXISID_FUZZ_FLAGS})
target_link_libraries(axisid_fuzz_readers PUBLIC Eigen3::Eigen
  PRIVATE nlohmann_json::nlohmann_json fmt::fmt PkgConfig::NETTLE PkgConfig::MATIO PkgConfig::HDF5 ZLIB::ZLIB
          PkgConfig::DEFLATE)

set(AXISID_FUZZ_HARNESSES fuzz_log_csv fuzz_log_mat fuzz_model_file fuzz_geometry fuzz_scenario
    fuzz_measurements)
add_custom_target(fuzz)
foreach(h ${AXISID_FUZZ_HARNESSES})
  add_executable(${h} ${h}.cpp)
  target_link_libraries(${h} PRIVATE axisid_fuzz_readers)
  target_compile_options(${h} PRIVATE -fsanitize=fuzzer,address,undefined
                         -fno-sanitize-recover=undefined -fno-omit-frame-pointer -g -Wall -Wextra)
  target_link_options(${h} PRIVATE -fsanitize=fuzzer,address,undefined)
  add_dependencies(fuzz ${h})
endforeach()

# Writes the synthetic .mat seeds (corpus/log_mat) with libmatio; not instrumented.
add_executable(make_mat_seeds make_mat_seeds.cpp)
target_link_libraries(make_mat_seeds PRIVATE PkgConfig::MATIO)
