# Work around the hard-coded build-machine paths in the ROS 2 pip wheels' CMake exports.
#
# The wheels' `export_<pkg>__rosidl_generator_pyExport.cmake` files (std_msgs,
# builtin_interfaces, service_msgs, ...) carry INTERFACE_INCLUDE_DIRECTORIES such as
#   /opt/python/cp311-cp311/include/python3.11
#   /opt/python/cp311-cp311/lib/python3.11/site-packages/numpy/_core/include
# which exist only on the machine that built the wheels, so CMake stops at generate time
# with "Imported target ... includes non-existent path".
#
# scripts/setup.sh passes this file as CMAKE_PROJECT_INCLUDE.  At the end of the
# configure step (cmake_language(DEFER), CMake >= 3.21) it rewrites those entries of
# every imported target to this environment's Python and NumPy include directories.
# Unlike editing the installed files it survives a reinstall of a message wheel.
# On a machine with an apt ROS 2 it is not needed and changes nothing.

if(CMAKE_VERSION VERSION_LESS 3.21)
  message(FATAL_ERROR
    "fix_wheel_include_dirs.cmake needs CMake >= 3.21 (cmake_language(DEFER)); "
    "found ${CMAKE_VERSION}")
endif()

if(NOT Python3_EXECUTABLE)
  message(FATAL_ERROR
    "fix_wheel_include_dirs.cmake: pass -DPython3_EXECUTABLE=<venv python>")
endif()

execute_process(
  COMMAND "${Python3_EXECUTABLE}" -c
    "import sysconfig, numpy; print(sysconfig.get_paths()['include']); print(numpy.get_include())"
  OUTPUT_VARIABLE _subfix_out
  RESULT_VARIABLE _subfix_rc
  OUTPUT_STRIP_TRAILING_WHITESPACE)
if(NOT _subfix_rc EQUAL 0)
  message(FATAL_ERROR
    "fix_wheel_include_dirs.cmake: ${Python3_EXECUTABLE} cannot report its include "
    "directories (is numpy installed?)")
endif()
string(REPLACE "\n" ";" _subfix_out "${_subfix_out}")
list(GET _subfix_out 0 SUBFIX_PYTHON_INCLUDE)
list(GET _subfix_out 1 SUBFIX_NUMPY_INCLUDE)

function(_subfix_rewrite_imported_targets)
  get_property(_targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  set(_count 0)
  foreach(_t IN LISTS _targets)
    get_target_property(_dirs ${_t} INTERFACE_INCLUDE_DIRECTORIES)
    if(NOT _dirs OR NOT _dirs MATCHES "/opt/python/")
      continue()
    endif()
    set(_new "")
    foreach(_d IN LISTS _dirs)
      if(_d MATCHES "^/opt/python/[^/]+/lib/python3[.][0-9]+/site-packages/numpy/.*include$")
        set(_d "${SUBFIX_NUMPY_INCLUDE}")
      elseif(_d MATCHES "^/opt/python/[^/]+/include/python3[.][0-9]+")
        set(_d "${SUBFIX_PYTHON_INCLUDE}")
      elseif(_d MATCHES "^/opt/python/")
        message(FATAL_ERROR
          "fix_wheel_include_dirs.cmake: imported target ${_t} has an unknown "
          "build-machine include path '${_d}'; extend the rewrite rules")
      endif()
      list(APPEND _new "${_d}")
    endforeach()
    list(REMOVE_DUPLICATES _new)
    set_target_properties(${_t} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_new}")
    math(EXPR _count "${_count} + 1")
  endforeach()
  message(STATUS "fix_wheel_include_dirs: rewrote /opt/python include paths of ${_count} imported targets")
endfunction()

cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _subfix_rewrite_imported_targets)
