# Python module `lcollision` (pybind11) for Debian's /usr/bin/python3, whose python3-torch
# is the same 1.13 build as libtorch-dev (one libtorch in the process).
#
#   build tree:  PYTHONPATH=<build>/python /usr/bin/python3 -c "import lcollision"
#   install:     cmake --install <build>   (into LCOL_PYTHON_INSTALL_DIR, Debian's dist-packages)
#   tests:       ctest -L python           (pytest on python/tests)
set(LCOL_PYTHON_EXECUTABLE "/usr/bin/python3" CACHE FILEPATH
    "Python interpreter the module is built for (Debian's, which has python3-torch)")
if(NOT EXISTS "${LCOL_PYTHON_EXECUTABLE}")
  message(STATUS "lcollision Python module skipped: no ${LCOL_PYTHON_EXECUTABLE}")
  return()
endif()
# pybind11's FindPython mode with the interpreter fixed (never a pyenv python3 on PATH).
set(PYBIND11_FINDPYTHON ON)
set(Python_EXECUTABLE "${LCOL_PYTHON_EXECUTABLE}")
find_package(Python 3 COMPONENTS Interpreter Development.Module QUIET)
if(NOT Python_FOUND)
  message(STATUS "lcollision Python module skipped: no Python development files (python3-dev)")
  return()
endif()
find_package(pybind11 CONFIG QUIET)
if(NOT pybind11_FOUND)
  message(STATUS "lcollision Python module skipped: pybind11 not found (apt-get install pybind11-dev)")
  return()
endif()
message(STATUS "lcollision Python module: pybind11 ${pybind11_VERSION}, ${Python_EXECUTABLE} ${Python_VERSION}")

# The extension is a shared object, so the libraries it links must be position-independent
# code. Rather than make lcol_core & co. PIC for every program (-fPIC measured ~3% slower
# self-collision detection on SCAPE), the module links PIC copies built here from the same
# sources with the same include paths, definitions, options and dependencies (read from the
# original targets, so sources added there follow).
set(LCOL_PY_LIBS lcol_core lcol_acap lcol_nn lcol_response)
function(lcol_py_map out)  # lcol_<x> -> lcol_<x>_py in a list of link items (genexes too)
  set(items)
  foreach(it IN LISTS ARGN)
    foreach(lib IN LISTS LCOL_PY_LIBS)
      string(REGEX REPLACE "(^|[:<>,;])${lib}($|[:<>,;])" "\\1${lib}_py\\2" it "${it}")
    endforeach()
    list(APPEND items "${it}")
  endforeach()
  set(${out} "${items}" PARENT_SCOPE)
endfunction()
foreach(lib IN LISTS LCOL_PY_LIBS)
  get_target_property(srcs ${lib} SOURCES)
  get_target_property(src_dir ${lib} SOURCE_DIR)
  set(abs)
  foreach(f IN LISTS srcs)
    if(IS_ABSOLUTE "${f}")
      list(APPEND abs "${f}")
    else()
      list(APPEND abs "${src_dir}/${f}")
    endif()
  endforeach()
  add_library(${lib}_py STATIC ${abs})
  set_target_properties(${lib}_py PROPERTIES POSITION_INDEPENDENT_CODE ON)
  foreach(prop INCLUDE_DIRECTORIES INTERFACE_INCLUDE_DIRECTORIES COMPILE_DEFINITIONS
               INTERFACE_COMPILE_DEFINITIONS COMPILE_OPTIONS INTERFACE_COMPILE_OPTIONS
               COMPILE_FEATURES CXX_STANDARD)
    get_target_property(v ${lib} ${prop})
    if(v)
      set_property(TARGET ${lib}_py PROPERTY ${prop} "${v}")
    endif()
  endforeach()
  # -fPIC alone would let GCC treat global functions as interposable (no inlining across them).
  target_compile_options(${lib}_py PRIVATE -fno-semantic-interposition)
  foreach(prop LINK_LIBRARIES INTERFACE_LINK_LIBRARIES)
    get_target_property(v ${lib} ${prop})
    if(v)
      lcol_py_map(v ${v})
      set_property(TARGET ${lib}_py PROPERTY ${prop} "${v}")
    endif()
  endforeach()
endforeach()

set(LCOL_PY_PACKAGE_DIR "${CMAKE_CURRENT_BINARY_DIR}/lcollision")
pybind11_add_module(_lcollision MODULE NO_EXTRAS src/module.cpp)  # no LTO (static libs without it)
target_link_libraries(_lcollision PRIVATE lcol_response_py lcol_nn_py lcol_acap_py lcol_core_py TBB::tbb)
set_target_properties(_lcollision PROPERTIES LIBRARY_OUTPUT_DIRECTORY "${LCOL_PY_PACKAGE_DIR}")

# The pure-Python part of the package, copied next to the extension on every build.
file(GLOB LCOL_PY_SOURCES CONFIGURE_DEPENDS "${CMAKE_CURRENT_SOURCE_DIR}/lcollision/*.py")
add_custom_command(TARGET _lcollision POST_BUILD
  COMMAND ${CMAKE_COMMAND} -E copy_if_different ${LCOL_PY_SOURCES} "${LCOL_PY_PACKAGE_DIR}/"
  COMMENT "lcollision: Python sources into ${LCOL_PY_PACKAGE_DIR}")

# Debian's python3 searches <prefix>/lib/python3.X/dist-packages for both /usr/local (the
# default prefix) and /usr; relative, so `cmake --install <build> --prefix P` is honoured.
set(LCOL_PYTHON_INSTALL_DIR "lib/python${Python_VERSION_MAJOR}.${Python_VERSION_MINOR}/dist-packages"
    CACHE STRING "Where cmake --install puts the lcollision package (relative: under the prefix)")
install(TARGETS _lcollision LIBRARY DESTINATION "${LCOL_PYTHON_INSTALL_DIR}/lcollision")
install(FILES ${LCOL_PY_SOURCES} DESTINATION "${LCOL_PYTHON_INSTALL_DIR}/lcollision")

# --- tests: pytest, registered with ctest (label python); with LCOL_BUILD_TESTS, or alone with
# -DLCOL_BUILD_PYTHON_TESTS=ON (then: ctest --test-dir <build>/python) ---
if(LCOL_BUILD_TESTS OR LCOL_BUILD_PYTHON_TESTS)
  execute_process(COMMAND "${Python_EXECUTABLE}" -c "import pytest, numpy, torch"
                  RESULT_VARIABLE LCOL_PY_TEST_DEPS OUTPUT_QUIET ERROR_QUIET)
  if(NOT LCOL_PY_TEST_DEPS EQUAL 0)
    message(STATUS "lcollision Python tests skipped: ${Python_EXECUTABLE} lacks pytest/numpy/torch")
  else()
    enable_testing()
    # A tiny tube pose space and a small smooth detector for the learned-side tests.
    add_executable(lcol_py_test_model tests/make_test_model.cpp)
    target_link_libraries(lcol_py_test_model PRIVATE lcol_response lcol_nn lcol_acap lcol_core)
    target_include_directories(lcol_py_test_model PRIVATE "${CMAKE_SOURCE_DIR}/tests")
    if(NOT DEFINED LCOL_SHARED_DATA)
      set(LCOL_SHARED_DATA "${CMAKE_SOURCE_DIR}/../shared/data" CACHE PATH "Folder with scape/ and vlasic-samba/")
    endif()
    add_test(NAME python_bindings
      COMMAND "${Python_EXECUTABLE}" -m pytest -q -p no:cacheprovider "${CMAKE_CURRENT_SOURCE_DIR}/tests")
    set_tests_properties(python_bindings PROPERTIES LABELS python TIMEOUT 600
      ENVIRONMENT "PYTHONPATH=${CMAKE_CURRENT_BINARY_DIR};LCOL_CLI=$<TARGET_FILE:lcollision>;LCOL_TEST_MODEL_TOOL=$<TARGET_FILE:lcol_py_test_model>;LCOL_SHARED_DATA=${LCOL_SHARED_DATA};PYTHONDONTWRITEBYTECODE=1")
  endif()
endif()
