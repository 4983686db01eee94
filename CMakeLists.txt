cmake_minimum_required(VERSION 3.25)
project(axisid VERSION 0.1.0 LANGUAGES CXX
        DESCRIPTION "System identification and axis dynamics of a dental-implant robot wrist")

include(GNUInstallDirs)

# Tests and benchmarks are built when axisid is the top-level project, not when a consumer
# includes it with add_subdirectory (docs/user-guide.md, "Using axisid from C++").
option(AXISID_BUILD_TESTS "Build the unit and CLI tests" ${PROJECT_IS_TOP_LEVEL})
option(AXISID_BUILD_BENCH "Build the axisid-bench Google Benchmark program" ${PROJECT_IS_TOP_LEVEL})
option(AXISID_INSTALL "Install the program, the libraries, the headers and the CMake package"
       ${PROJECT_IS_TOP_LEVEL})
# The Python module (apps/python, docs/python.md): on by default when axisid is the top-level
# project and pybind11 (Debian pybind11-dev) and a Python 3 with numpy are found; off by default
# in a sanitizer build (an ASan-instrumented module does not load into Debian's interpreter).
set(_axisid_python_default OFF)
if(PROJECT_IS_TOP_LEVEL AND NOT AXISID_SANITIZE)
  # Debian's interpreter (the one python3-numpy and python3-pybind11 belong to) unless told
  # otherwise: an interpreter earlier on PATH (pyenv, conda) may lack numpy.
  if(NOT DEFINED Python3_EXECUTABLE AND EXISTS /usr/bin/python3)
    set(Python3_EXECUTABLE /usr/bin/python3 CACHE FILEPATH "Python 3 of the axisid module")
  endif()
  find_package(Python3 3.9 QUIET COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.10 CONFIG QUIET)
  if(Python3_FOUND AND pybind11_FOUND)
    execute_process(COMMAND ${Python3_EXECUTABLE} -c "import numpy"
                    RESULT_VARIABLE _axisid_numpy OUTPUT_QUIET ERROR_QUIET)
    if(_axisid_numpy EQUAL 0)
      set(_axisid_python_default ON)
    endif()
  endif()
endif()
option(AXISID_BUILD_PYTHON "Build the Python module axisid (pybind11, numpy)" ${_axisid_python_default})
option(AXISID_BUILD_FUZZ "Build libFuzzer harnesses (needs clang)" OFF)
option(AXISID_SANITIZE "Build with AddressSanitizer and UndefinedBehaviorSanitizer" OFF)
set(AXISID_SHARED_DIR "${CMAKE_CURRENT_SOURCE_DIR}/../shared" CACHE PATH
    "Location of the shared data folder (EMPS benchmark data)")

if(PROJECT_IS_TOP_LEVEL AND NOT CMAKE_BUILD_TYPE AND NOT CMAKE_CONFIGURATION_TYPES)
  set(CMAKE_BUILD_TYPE Release CACHE STRING "Build type" FORCE)
endif()

# --- dependencies: Debian 12 packages only (see docs/dependencies.md) -------------------------
find_package(Eigen3 3.4 REQUIRED NO_MODULE)
find_package(SUNDIALS 6.4 REQUIRED)
find_package(NLopt REQUIRED)
find_package(Ceres 2.1 REQUIRED)
find_package(Boost 1.74 REQUIRED)
find_package(nlohmann_json 3.10 REQUIRED)
find_package(CLI11 2.1 REQUIRED)
find_package(fmt REQUIRED)
find_package(ZLIB REQUIRED)
find_package(PkgConfig REQUIRED)
if(AXISID_BUILD_PYTHON)
  find_package(Python3 3.9 REQUIRED COMPONENTS Interpreter Development.Module)
  find_package(pybind11 2.10 CONFIG REQUIRED)
endif()
pkg_check_modules(MATIO REQUIRED IMPORTED_TARGET matio)
pkg_check_modules(NETTLE REQUIRED IMPORTED_TARGET nettle)
# libdeflate: the .mat reader inflates compressed variables with it (docs/dependencies.md).
pkg_check_modules(DEFLATE REQUIRED IMPORTED_TARGET libdeflate)
# SUNDIALS (CVODE and its serial vector), Nettle, zlib and libdeflate, static in this project's programs
# too: five shared libraries fewer to load and relocate, about 0.7 ms of every process start
# (docs/dependencies.md). The libraries, the Python module and the installed package link them
# as Debian describes them.
option(AXISID_STATIC_SMALL "Link SUNDIALS, Nettle, zlib and libdeflate statically into this project's programs" ON)
if(AXISID_STATIC_SMALL)
  find_library(AXISID_CVODE_ARCHIVE NAMES libsundials_cvode.a)
  find_library(AXISID_NVECSERIAL_ARCHIVE NAMES libsundials_nvecserial.a)
  find_library(AXISID_NETTLE_ARCHIVE NAMES libnettle.a)
  find_library(AXISID_Z_ARCHIVE NAMES libz.a)
  find_library(AXISID_DEFLATE_ARCHIVE NAMES libdeflate.a)
  if(AXISID_CVODE_ARCHIVE AND AXISID_NVECSERIAL_ARCHIVE AND AXISID_NETTLE_ARCHIVE
     AND AXISID_Z_ARCHIVE AND AXISID_DEFLATE_ARCHIVE)
    add_library(axisid_sundials_static INTERFACE)
    target_include_directories(axisid_sundials_static INTERFACE
                               $<TARGET_PROPERTY:SUNDIALS::cvode_shared,INTERFACE_INCLUDE_DIRECTORIES>)
    target_link_libraries(axisid_sundials_static INTERFACE ${AXISID_CVODE_ARCHIVE}
                          ${AXISID_NVECSERIAL_ARCHIVE} m)
    add_library(axisid_nettle_static INTERFACE)
    target_include_directories(axisid_nettle_static INTERFACE ${NETTLE_INCLUDE_DIRS})
    target_link_libraries(axisid_nettle_static INTERFACE ${AXISID_NETTLE_ARCHIVE})
    add_library(axisid_zlib_static INTERFACE)
    target_include_directories(axisid_zlib_static INTERFACE ${ZLIB_INCLUDE_DIRS})
    target_link_libraries(axisid_zlib_static INTERFACE ${AXISID_Z_ARCHIVE})
    add_library(axisid_deflate_static INTERFACE)
    target_include_directories(axisid_deflate_static INTERFACE ${DEFLATE_INCLUDE_DIRS})
    target_link_libraries(axisid_deflate_static INTERFACE ${AXISID_DEFLATE_ARCHIVE})
  else()
    message(STATUS "axisid: static SUNDIALS/Nettle/zlib/libdeflate archives not found, the programs link them shared")
    set(AXISID_STATIC_SMALL OFF)
  endif()
endif()
# This project's programs link libmatio and libhdf5 statically (Debian ships both archives):
# the shared libhdf5 brings libcurl and its TLS, Kerberos and LDAP chain, 30 of the 63 shared
# libraries the program loaded, about 15 ms of every process start (docs/benchmarks.md). Shared
# objects (the Python module) and the installed package keep the shared libraries: Debian's
# archives are not position-independent.
option(AXISID_STATIC_MATIO "Link libmatio and libhdf5 statically into this project's programs" ON)
if(AXISID_STATIC_MATIO)
  find_library(AXISID_MATIO_ARCHIVE NAMES libmatio.a)
  find_library(AXISID_HDF5_ARCHIVE NAMES libhdf5.a PATHS ${MATIO_LIBRARY_DIRS}
               PATH_SUFFIXES hdf5/serial hdf5/serial/lib NO_DEFAULT_PATH)
  find_library(AXISID_SZ_LIBRARY NAMES sz)
  # libsz and libaec (HDF5's szip filter) and zlib: archives too with AXISID_STATIC_SMALL.
  find_library(AXISID_SZ_ARCHIVE NAMES libsz.a)
  find_library(AXISID_AEC_ARCHIVE NAMES libaec.a)
  if(AXISID_STATIC_SMALL AND AXISID_SZ_ARCHIVE AND AXISID_AEC_ARCHIVE)
    set(_hdf5_filters ${AXISID_SZ_ARCHIVE} ${AXISID_AEC_ARCHIVE} ${AXISID_Z_ARCHIVE})
  else()
    set(_hdf5_filters ${AXISID_SZ_LIBRARY} ZLIB::ZLIB)
  endif()
  if(AXISID_MATIO_ARCHIVE AND AXISID_HDF5_ARCHIVE AND AXISID_SZ_LIBRARY)
    add_library(axisid_matio_static INTERFACE)
    target_include_directories(axisid_matio_static INTERFACE ${MATIO_INCLUDE_DIRS})
    target_link_libraries(axisid_matio_static INTERFACE ${AXISID_MATIO_ARCHIVE}
                          ${AXISID_HDF5_ARCHIVE} ${_hdf5_filters} m dl)
  else()
    message(STATUS "axisid: static libmatio/libhdf5 not found, the programs link them shared")
    set(AXISID_STATIC_MATIO OFF)
  endif()
endif()
# Ceres's chain, static in this project's programs too (Debian ships every archive): Debian's
# libceres.a brings glog, gflags, SuiteSparse, LAPACK, BLAS, ATLAS and gfortran as shared
# libraries, 20 of the program's 33; loading and relocating them was about 3.5 ms of every
# process start, a twentieth of an open-loop EMPS fit (docs/benchmarks.md). libunwind (glog's)
# and METIS (CHOLMOD's) stay shared: Debian's libunwind.a is not position-independent and
# METIS has no archive without libmetis-dev. Shared objects (the Python module) and the
# installed package keep Ceres::ceres as Debian's package describes it.
option(AXISID_STATIC_CERES "Link Ceres's dependencies statically into this project's programs" ON)
if(AXISID_STATIC_CERES)
  get_target_property(_ceres_location Ceres::ceres LOCATION)
  set(_missing "")
  if(NOT _ceres_location MATCHES "\\.a$")
    set(_missing "libceres.a")
  endif()
  set(_archives "")
  foreach(_name glog gflags spqr cholmod amd camd ccolamd colamd suitesparseconfig cxsparse lapack
                f77blas atlas blas gfortran quadmath gomp)
    find_library(AXISID_${_name}_ARCHIVE NAMES lib${_name}.a
                 HINTS ${CMAKE_CXX_IMPLICIT_LINK_DIRECTORIES})
    if(AXISID_${_name}_ARCHIVE)
      list(APPEND _archives ${AXISID_${_name}_ARCHIVE})
    else()
      list(APPEND _missing lib${_name}.a)
    endif()
  endforeach()
  find_library(AXISID_UNWIND_LIBRARY NAMES unwind)
  find_library(AXISID_METIS_LIBRARY NAMES metis libmetis.so.5)
  foreach(_lib AXISID_UNWIND_LIBRARY AXISID_METIS_LIBRARY)
    if(NOT ${_lib})
      list(APPEND _missing ${_lib})
    endif()
  endforeach()
  if(_missing STREQUAL "")
    add_library(axisid_ceres_static INTERFACE)
    target_include_directories(axisid_ceres_static INTERFACE
                               $<TARGET_PROPERTY:Ceres::ceres,INTERFACE_INCLUDE_DIRECTORIES>)
    # One group: SuiteSparse, LAPACK, ATLAS's BLAS and gfortran refer to each other.
    # libgcc_s is named before libunwind: both define the C++ unwinder's entry points
    # (_Unwind_RaiseException, ...), and the first in the program's list of libraries serves
    # every throw. libunwind's took 0.1-1 ms per exception (it searches the unwind tables without
    # libgcc's index); libgcc's takes about a microsecond. glog uses libunwind's own API only.
    target_link_libraries(axisid_ceres_static INTERFACE ${_ceres_location}
                          "-Wl,--start-group" ${_archives} "-Wl,--end-group"
                          "-Wl,--push-state,--no-as-needed" gcc_s "-Wl,--pop-state"
                          ${AXISID_UNWIND_LIBRARY} ${AXISID_METIS_LIBRARY} Threads::Threads rt
                          Eigen3::Eigen)
  else()
    message(STATUS "axisid: ${_missing} not found, the programs link Ceres's chain shared")
    set(AXISID_STATIC_CERES OFF)
  endif()
endif()
# axisid_link_static_in_programs(<target> <option> <static> <shared>...): <target> links
# <static> (an interface target of archives, above) where an executable links it and <option> is
# ON, and <shared> everywhere else: shared objects (the Python module), the installed package,
# or <option> OFF. TYPE is the linking target's: the expression is evaluated where <target> is
# linked.
function(axisid_link_static_in_programs target option static)
  if(NOT ${option})
    target_link_libraries(${target} PRIVATE ${ARGN})
    return()
  endif()
  set(exe "$<STREQUAL:$<TARGET_PROPERTY:TYPE>,EXECUTABLE>")
  target_link_libraries(${target} PRIVATE "$<BUILD_INTERFACE:$<${exe}:${static}>>")
  foreach(lib ${ARGN})
    target_link_libraries(${target} PRIVATE "$<BUILD_INTERFACE:$<$<NOT:${exe}>:${lib}>>"
                          "$<INSTALL_INTERFACE:${lib}>")
  endforeach()
endfunction()
# libhdf5 (serial, the one libmatio links): the .mat reader checks v7.3 files before libmatio reads them.
pkg_check_modules(HDF5 REQUIRED IMPORTED_TARGET hdf5-serial)

# Per-target settings, applied through this interface target.
add_library(axisid_warnings INTERFACE)
target_compile_options(axisid_warnings INTERFACE -Wall -Wextra -Wpedantic)
target_compile_features(axisid_warnings INTERFACE cxx_std_20)  # the libraries also require it PUBLIC
if(AXISID_SANITIZE)
  target_compile_options(axisid_warnings INTERFACE -fsanitize=address,undefined -fno-omit-frame-pointer
                         -fno-sanitize-recover=undefined)
  target_link_options(axisid_warnings INTERFACE -fsanitize=address,undefined)
endif()

add_subdirectory(libaxis)
add_subdirectory(libident)
add_subdirectory(libreport)
add_subdirectory(apps)

# --- the installed CMake package: find_package(axisid CONFIG) gives axisid::axis, axisid::ident,
# axisid::figures, axisid::report
if(AXISID_INSTALL)
  include(CMakePackageConfigHelpers)
  set(AXISID_CMAKE_DIR ${CMAKE_INSTALL_LIBDIR}/cmake/axisid)
  install(TARGETS axisid_axis axisid_ident axisid_figures axisid_report EXPORT axisidTargets
          ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR}
          LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR}
          RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR}
          INCLUDES DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
  install(EXPORT axisidTargets NAMESPACE axisid:: DESTINATION ${AXISID_CMAKE_DIR})
  configure_package_config_file(cmake/axisidConfig.cmake.in
    ${CMAKE_CURRENT_BINARY_DIR}/axisidConfig.cmake INSTALL_DESTINATION ${AXISID_CMAKE_DIR})
  write_basic_package_version_file(${CMAKE_CURRENT_BINARY_DIR}/axisidConfigVersion.cmake
    COMPATIBILITY SameMinorVersion)
  install(FILES ${CMAKE_CURRENT_BINARY_DIR}/axisidConfig.cmake
                ${CMAKE_CURRENT_BINARY_DIR}/axisidConfigVersion.cmake
          DESTINATION ${AXISID_CMAKE_DIR})
endif()

if(AXISID_BUILD_TESTS)
  enable_testing()
  add_subdirectory(tests)
endif()

if(AXISID_BUILD_FUZZ)
  add_subdirectory(tests/fuzz)
endif()
