find_package(GTest REQUIRED)
include(GoogleTest)

# One test program per area; every *_test.cpp of the folder belongs to it.
function(axisid_test_area area)
  file(GLOB srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/${area}/*_test.cpp)
  if(NOT srcs)
    return()
  endif()
  set(target axisid_${area}_tests)
  add_executable(${target} ${srcs})
  target_include_directories(${target} PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/support
                             ${PROJECT_SOURCE_DIR}/libaxis/src ${PROJECT_SOURCE_DIR}/libident/src)
  target_link_libraries(${target} PRIVATE axisid::report axisid::ident axisid::axis axisid_warnings
                        GTest::gtest GTest::gtest_main nlohmann_json::nlohmann_json fmt::fmt)
  # GCC 12 warns -Wrestrict on `"literal" + std::string` (a false positive, GCC bug 105329),
  # which the tests build their command lines with.
  if(CMAKE_CXX_COMPILER_ID STREQUAL "GNU" AND CMAKE_CXX_COMPILER_VERSION VERSION_LESS 13)
    target_compile_options(${target} PRIVATE -Wno-restrict)
  endif()
  # log_mat_test writes HDF5 files: libhdf5's headers, and the libhdf5 the libraries use (the
  # static archive comes with axisid::ident when AXISID_STATIC_MATIO is on).
  target_include_directories(${target} PRIVATE ${HDF5_INCLUDE_DIRS})
  if(NOT AXISID_STATIC_MATIO)
    target_link_libraries(${target} PRIVATE PkgConfig::HDF5)
  endif()
  target_compile_definitions(${target} PRIVATE
    AXISID_SHARED_DIR="${AXISID_SHARED_DIR}"
    AXISID_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
    AXISID_BINARY="$<TARGET_FILE:axisid>")
  add_dependencies(${target} axisid)
  gtest_discover_tests(${target} DISCOVERY_TIMEOUT 60 PROPERTIES TIMEOUT 600)
endfunction()

foreach(area axis wrist ident report apps)
  axisid_test_area(${area})
endforeach()

# Python tests (pytest, tests/python): one ctest test per file, on the importable tree
# build/python, with the axisid binary to compare against.
if(AXISID_BUILD_PYTHON)
  file(GLOB py_tests CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/python/test_*.py)
  foreach(f ${py_tests})
    get_filename_component(name ${f} NAME_WE)
    add_test(NAME python.${name}
             COMMAND ${Python3_EXECUTABLE} -m pytest -q -p no:cacheprovider ${f}
             WORKING_DIRECTORY ${CMAKE_CURRENT_SOURCE_DIR}/python)
    set_tests_properties(python.${name} PROPERTIES TIMEOUT 900 ENVIRONMENT
      "PYTHONPATH=${AXISID_PYTHON_DIR};PYTHONDONTWRITEBYTECODE=1;MPLBACKEND=Agg;AXISID_BINARY=$<TARGET_FILE:axisid>;AXISID_SOURCE_DIR=${PROJECT_SOURCE_DIR};AXISID_SHARED_DIR=${AXISID_SHARED_DIR};AXISID_BUILD_DIR=${PROJECT_BINARY_DIR};AXISID_CMAKE=${CMAKE_COMMAND}")
  endforeach()
endif()

# The layout of the C++ sources (.clang-format; docs/tests.md): every tracked .cpp, .hpp and .h
# is as clang-format 14 writes it (tests/format/check.sh, about 2 s). Skipped, saying why,
# without clang-format 14 (.ci/deps.sh installs Debian's) or outside a git checkout.
find_program(AXISID_CLANG_FORMAT NAMES clang-format-14 clang-format)
if(AXISID_CLANG_FORMAT)
  set(_axisid_clang_format ${AXISID_CLANG_FORMAT})
else()
  set(_axisid_clang_format clang-format)  # not found: the script says so and skips
endif()
add_test(NAME format.check
         COMMAND bash ${CMAKE_CURRENT_SOURCE_DIR}/format/check.sh ${PROJECT_SOURCE_DIR}
                 ${_axisid_clang_format})
set_tests_properties(format.check PROPERTIES SKIP_RETURN_CODE 77 TIMEOUT 300)

# The user guide's examples against the program (docs/tools/guide.py; docs/user-guide.md, "How
# this guide is kept true"): every marked command of docs/user-guide.md is run and its output
# compared with the text (about 15 s), and a test that the check fails on a changed output.
# Debian's python3 only, no other package. Not in the sanitizer build: the guide holds the
# release build's output (and the sanitizers' own reports would be differences).
if(EXISTS /usr/bin/python3 AND NOT AXISID_SANITIZE)
  add_test(NAME docs.guide_check
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/docs/tools/guide.py --check
                   --binary $<TARGET_FILE:axisid> --shared ${AXISID_SHARED_DIR})
  # docs/validation.md's compare examples (EMPS and theta4 models), by the same script.
  add_test(NAME docs.validation_check
           COMMAND /usr/bin/python3 ${PROJECT_SOURCE_DIR}/docs/tools/guide.py --check
                   --guide ${PROJECT_SOURCE_DIR}/docs/validation.md
                   --binary $<TARGET_FILE:axisid> --shared ${AXISID_SHARED_DIR})
  add_test(NAME docs.guide_check_fails_on_a_changed_output
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/docs/guide_check_test.py)
  # make demo's script from the build, into the build tree: every report and the index written
  # (the script once broke on a missing parent folder with nothing in the suite to notice).
  add_test(NAME demo.runs_from_the_build
           COMMAND bash -c "rm -rf '${CMAKE_CURRENT_BINARY_DIR}/demo-report' && bash '${PROJECT_SOURCE_DIR}/apps/demo.sh' >/dev/null && for f in index.html theta4/fit/index.html theta5/validation/index.html theta6/validation.json models/theta6.json wrist_t5t6.png; do test -s '${CMAKE_CURRENT_BINARY_DIR}/demo-report/'$f || { echo missing $f; exit 1; }; done")
  set_tests_properties(demo.runs_from_the_build PROPERTIES TIMEOUT 600 ENVIRONMENT
    "AXISID_BINARY=$<TARGET_FILE:axisid>;AXISID_DEMO_OUT=${CMAKE_CURRENT_BINARY_DIR}/demo-report;AXISID_SHARED_DIR=${AXISID_SHARED_DIR}")
  set_tests_properties(docs.guide_check docs.validation_check
                     docs.guide_check_fails_on_a_changed_output PROPERTIES
    TIMEOUT 600 ENVIRONMENT
    "AXISID_BINARY=$<TARGET_FILE:axisid>;AXISID_SOURCE_DIR=${PROJECT_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1")
endif()
