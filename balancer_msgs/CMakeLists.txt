cmake_minimum_required(VERSION 3.21)
project(balancer_msgs NONE)
# rosidl's generators compile C/C++ typesupport libraries: enable the languages it needs.
enable_language(C CXX)

# scikit-build-core puts only site-packages folders on CMAKE_PREFIX_PATH; the ROS wheels lay
# their CMake packages into the environment's prefix, three levels up from site-packages.
if(DEFINED SKBUILD)
  foreach(_path IN LISTS CMAKE_PREFIX_PATH)
    if(_path MATCHES "/lib/python[0-9.]+/site-packages$")
      cmake_path(GET _path PARENT_PATH _lib_python)
      cmake_path(GET _lib_python PARENT_PATH _lib)
      cmake_path(GET _lib PARENT_PATH _env_prefix)
      list(APPEND CMAKE_PREFIX_PATH "${_env_prefix}")
    endif()
  endforeach()
endif()

find_package(ament_cmake REQUIRED)

# Under pip (scikit-build-core) the install prefix is a staging folder and nothing sets
# AMENT_PREFIX_PATH, so rosidl would not find the typesupports: point it at ament_cmake's prefix.
if(NOT DEFINED ENV{AMENT_PREFIX_PATH})
  cmake_path(GET ament_cmake_DIR PARENT_PATH _share_pkg)
  cmake_path(GET _share_pkg PARENT_PATH _share)
  cmake_path(GET _share PARENT_PATH _prefix)
  set(ENV{AMENT_PREFIX_PATH} "${_prefix}")
  message(STATUS "AMENT_PREFIX_PATH unset: using ${_prefix}")
endif()

find_package(rosidl_default_generators REQUIRED)
find_package(std_msgs REQUIRED)
# Services (srv/) pull in service_msgs (the introspection events of Jazzy's rosidl): found here
# so that its imported targets get the include-directory fix below too.
find_package(service_msgs REQUIRED)

# The ROS 2 PyPI wheels export include directories of the machine that built them; CMake refuses
# non-existent ones. Drop those from every imported target (a no-op on a regular ROS install).
get_property(_imported DIRECTORY PROPERTY IMPORTED_TARGETS)
foreach(_target IN LISTS _imported)
  get_target_property(_dirs ${_target} INTERFACE_INCLUDE_DIRECTORIES)
  if(_dirs)
    set(_kept "")
    foreach(_dir IN LISTS _dirs)
      if(EXISTS "${_dir}" OR _dir MATCHES "^\\$<")
        list(APPEND _kept "${_dir}")
      endif()
    endforeach()
    set_target_properties(${_target} PROPERTIES INTERFACE_INCLUDE_DIRECTORIES "${_kept}")
  endif()
endforeach()

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/BalanceSetpoint.msg"
  "msg/ControllerState.msg"
  "msg/HipCommand.msg"
  "msg/PlantStatus.msg"
  "srv/ControllerStatus.srv"
  "srv/LinkStatus.srv"
  DEPENDENCIES std_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
