# The Python module `axisid` (docs/python.md): the pybind11 bindings (src/) build the extension
# axisid/_axisid; the package's Python files (axisid/) are copied beside it, so that
# build/python is an importable tree (PYTHONPATH=build/python), which the tests use.
pybind11_add_module(axisid_python MODULE NO_EXTRAS
  src/fit.cpp src/logs.cpp src/model.cpp src/module.cpp src/simulate.cpp src/validate.cpp
  src/wrist.cpp)
target_link_libraries(axisid_python PRIVATE axisid::report axisid::ident axisid::axis axisid_warnings)
set(AXISID_PYTHON_DIR ${PROJECT_BINARY_DIR}/python CACHE INTERNAL "importable tree of the module")
set_target_properties(axisid_python PROPERTIES OUTPUT_NAME _axisid
  LIBRARY_OUTPUT_DIRECTORY ${AXISID_PYTHON_DIR}/axisid
  CXX_VISIBILITY_PRESET hidden VISIBILITY_INLINES_HIDDEN ON)

set(axisid_python_files __init__.py __init__.pyi py.typed)
set(copied)
foreach(f ${axisid_python_files})
  add_custom_command(OUTPUT ${AXISID_PYTHON_DIR}/axisid/${f}
    COMMAND ${CMAKE_COMMAND} -E copy_if_different ${CMAKE_CURRENT_SOURCE_DIR}/axisid/${f}
            ${AXISID_PYTHON_DIR}/axisid/${f}
    DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/axisid/${f})
  list(APPEND copied ${AXISID_PYTHON_DIR}/axisid/${f})
endforeach()
add_custom_target(axisid_python_files ALL DEPENDS ${copied})
add_dependencies(axisid_python axisid_python_files)

# `cmake --install build --component python`: the package into AXISID_PYTHON_INSTALL_DIR (a
# venv's site-packages, docs/python.md); `pip install` (pyproject.toml here) is the other way.
set(AXISID_PYTHON_INSTALL_DIR "${CMAKE_INSTALL_LIBDIR}/python3/dist-packages" CACHE PATH
    "Where cmake --install puts the Python package axisid (a site-packages folder)")
if(AXISID_INSTALL)
  install(TARGETS axisid_python LIBRARY DESTINATION ${AXISID_PYTHON_INSTALL_DIR}/axisid
          COMPONENT python)
  list(TRANSFORM axisid_python_files PREPEND ${CMAKE_CURRENT_SOURCE_DIR}/axisid/)
  install(FILES ${axisid_python_files} DESTINATION ${AXISID_PYTHON_INSTALL_DIR}/axisid
          COMPONENT python)
endif()
