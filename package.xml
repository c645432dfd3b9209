<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>sdf_rotation_ros</name>
  <version>0.1.0</version>
  <description>
    Spacecraft attitude (rotational dynamics) simulator for hardware-in-the-loop tests of
    flight software: wrench commands at application points in, attitude and body rate out
    at a fixed rate. Implements the Spaceflight Dynamics Framework's rotational model.
  </description>
  <maintainer email="dev@sdf-rotation-ros.invalid">sdf_rotation_ros developers</maintainer>
  <license>Apache-2.0</license>

  <exec_depend>rclpy</exec_depend>
  <exec_depend>builtin_interfaces</exec_depend>
  <exec_depend>geometry_msgs</exec_depend>
  <exec_depend>std_srvs</exec_depend>
  <exec_depend>diagnostic_msgs</exec_depend>
  <exec_depend>rcl_interfaces</exec_depend>
  <exec_depend>rosgraph_msgs</exec_depend>
  <exec_depend>simulation_interfaces</exec_depend>
  <exec_depend>sensor_msgs</exec_depend>
  <exec_depend>tf2_msgs</exec_depend>
  <exec_depend>ament_index_python</exec_depend>
  <exec_depend>python3-numpy</exec_depend>
  <!-- the physics core's compiled per-step formulas (core/formulas.py, core/compiled.py) -->
  <exec_depend>python3-numba</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- Bags (sdf_rotation_ros.bags): rosbags reads them; the Python mcap package writes them. mcap has no
       rosdep key of its own: mcap-ros2-support (pip) depends on it and brings it. -->
  <exec_depend>python3-rosbags-pip</exec_depend>
  <exec_depend>mcap-ros2-support</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-regex</exec_depend>
  <!-- montecarlo: Dask distributed runs the campaign's batches. pyarrow (runs.parquet) has
       no Debian/Ubuntu package and no rosdep key: pip install pyarrow (README). -->
  <exec_depend>python3-dask</exec_depend>
  <exec_depend>python3-distributed</exec_depend>
  <!-- environment/: pyerfa, sgp4 and ppigrf have no rosdep key (rosdistro rosdep/python.yaml,
       checked 2026-12): pip install pyerfa sgp4 ppigrf (README). ppigrf needs pandas. -->
  <exec_depend>python3-pandas</exec_depend>

  <test_depend>python3-pytest</test_depend>
  <test_depend>python3-scipy</test_depend>

  <export>
    <build_type>ament_python</build_type>
    <!-- docs.ros.org: rosdoc2 builds docs/ (rosdoc2.yaml) -->
    <rosdoc2>rosdoc2.yaml</rosdoc2>
  </export>
</package>
