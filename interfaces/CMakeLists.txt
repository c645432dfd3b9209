cmake_minimum_required(VERSION 3.16)
# scripts/build_interfaces.sh's build of both message packages in one configure, with only the
# generators rclpy over rmw_fastrtps_cpp uses. Not a ROS package (colcon ignores interfaces/):
# each package's own CMakeLists.txt still builds it alone, with every generator.
project(sdf_rotation_ros_interfaces NONE)

find_package(ament_cmake REQUIRED)
# Registers every generator; the packages' own find_package() of it is then a no-op, and they
# inherit the list filtered here.
find_package(rosidl_default_generators REQUIRED)

# rclpy imports <pkg>_s__rosidl_typesupport_c (rosidl_generator_py), whose dispatch
# (rosidl_typesupport_c) hands rmw_fastrtps_cpp the two C typesupports it asks for:
# rosidl_typesupport_fastrtps_c (the CDR (de)serialisation) and
# rosidl_typesupport_introspection_c (the DDS type object it registers for every topic and
# service; without it creating a subscription fails: "failed to register type object").
# rosidl_generator_c holds the structs and the type descriptions
# (rosidl_generator_type_description: the type hashes). Nothing of C++ (rosidl_generator_cpp,
# rosidl_typesupport_cpp, *_fastrtps_cpp, *_introspection_cpp) is loaded by a Python process.
set(SDF_ROSIDL_GENERATORS
  rosidl_generator_type_description
  rosidl_generator_c
  rosidl_typesupport_fastrtps_c
  rosidl_typesupport_introspection_c
  rosidl_typesupport_c
  rosidl_generator_py
  CACHE STRING "the rosidl generators to run")
set(_kept "")
foreach(_extension ${AMENT_EXTENSIONS_rosidl_generate_idl_interfaces})
  string(REPLACE ":" ";" _parts "${_extension}")
  list(GET _parts 0 _generator)
  if(_generator IN_LIST SDF_ROSIDL_GENERATORS)
    list(APPEND _kept "${_extension}")
  endif()
endforeach()
set(AMENT_EXTENSIONS_rosidl_generate_idl_interfaces "${_kept}")
message(STATUS "rosidl generators: ${_kept}")

add_subdirectory(simulation_interfaces)
add_subdirectory(tf2_msgs)
