# Loaded by build_interfaces.sh through CMAKE_PROJECT_INCLUDE (the package's CMakeLists.txt is the
# one colcon builds, unchanged). The Jazzy wheels' exported `*__rosidl_generator_py` targets name
# the include directory of the Python that built them (a manylinux path such as
# /opt/python/cp311-cp311/include/python3.11, and its numpy's include directory), which do not
# exist here; CMake refuses to generate with a missing interface include directory. At the end of
# the directory this replaces them with this interpreter's (LIMBACT_PYTHON_INCLUDE_DIR,
# LIMBACT_NUMPY_INCLUDE_DIR) in every imported target.
function(_limbact_fix_wheel_python_includes)
  get_property(targets DIRECTORY "${CMAKE_SOURCE_DIR}" PROPERTY IMPORTED_TARGETS)
  foreach(target IN LISTS targets)
    get_target_property(dirs ${target} INTERFACE_INCLUDE_DIRECTORIES)
    if(dirs)
      list(TRANSFORM dirs REPLACE "^/opt/python/[^/]+/include/python[0-9.]+$" "${LIMBACT_PYTHON_INCLUDE_DIR}")
      list(TRANSFORM dirs REPLACE "^/opt/python/.*/numpy/_core/include$" "${LIMBACT_NUMPY_INCLUDE_DIR}")
      set_target_properties(${target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${dirs}")
    endif()
  endforeach()
endfunction()
cmake_language(DEFER DIRECTORY "${CMAKE_SOURCE_DIR}" CALL _limbact_fix_wheel_python_includes)
