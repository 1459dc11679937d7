# The Python package: `import flatmpc` (pybind11), built into build/python/
# so that PYTHONPATH=build/python finds it, installed by cmake --install into
# lib/python3/dist-packages. Not under the sanitizers (an instrumented
# extension needs the runtime preloaded into the interpreter).
add_library(flatmpc_python MODULE flatmpc_module.cpp)
target_link_libraries(flatmpc_python PRIVATE pybind11::module flatmpc::client flatmpc::partition)
set_target_properties(flatmpc_python PROPERTIES
  OUTPUT_NAME flatmpc
  PREFIX "${PYTHON_MODULE_PREFIX}"
  SUFFIX "${PYTHON_MODULE_EXTENSION}"
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/python
  CXX_VISIBILITY_PRESET hidden)
install(TARGETS flatmpc_python LIBRARY DESTINATION lib/python3/dist-packages)

if(FLATMPC_BUILD_TESTS)
  execute_process(COMMAND ${PYTHON_EXECUTABLE} -c "import pytest, numpy"
    RESULT_VARIABLE flatmpc_no_pytest OUTPUT_QUIET ERROR_QUIET)
  if(flatmpc_no_pytest EQUAL 0)
    add_test(NAME python.pytest
      COMMAND ${CMAKE_COMMAND} -E env PYTHONPATH=${CMAKE_BINARY_DIR}/python
        FLATMPC_BINARY=$<TARGET_FILE:flatmpc>
        FLATMPC_SOURCE_DIR=${PROJECT_SOURCE_DIR}
        ${PYTHON_EXECUTABLE} -m pytest -q -p no:cacheprovider ${CMAKE_CURRENT_SOURCE_DIR}/tests)
    set_tests_properties(python.pytest PROPERTIES TIMEOUT 600)
  else()
    message(STATUS "pytest or numpy missing for ${PYTHON_EXECUTABLE}: no Python tests "
      "(scripts/setup.sh installs python3-pytest and python3-numpy)")
  endif()
endif()
