<?xml version="1.0"?>
<?xml-model href="http://download.ros.org/schema/package_format3.xsd" schematypens="http://www.w3.org/2001/XMLSchema"?>
<package format="3">
  <name>piaug_nav</name>
  <version>0.1.0</version>
  <description>PIAug navigation stack for an off-road ATV: physics-informed augmented
    multimodal dynamics model, NN_OPT MPPI control, KISS-ICP costmapping, local maps,
    TartanDrive bag replay, simulator and training/evaluation pipeline.</description>
  <maintainer email="piaug@example.com">piaug_nav developers</maintainer>
  <license>Apache-2.0</license>

  <depend>rclpy</depend>
  <depend>piaug_msgs</depend>
  <depend>std_msgs</depend>
  <depend>builtin_interfaces</depend>
  <depend>geometry_msgs</depend>
  <depend>sensor_msgs</depend>
  <depend>nav_msgs</depend>
  <depend>rosgraph_msgs</depend>
  <depend>rcl_interfaces</depend>
  <depend>tf2_msgs</depend>
  <depend>diagnostic_msgs</depend>
  <depend>visualization_msgs</depend>
  <exec_depend>ament_index_python</exec_depend>

  <exec_depend>python3-numpy</exec_depend>
  <exec_depend>python3-scipy</exec_depend>
  <exec_depend>python3-yaml</exec_depend>
  <exec_depend>python3-opencv</exec_depend>
  <exec_depend>python3-matplotlib</exec_depend>
  <exec_depend>python3-tqdm</exec_depend>
  <!-- torch, rosbags and kiss-icp have no rosdep keys on every platform: install them with
       pip from requirements.txt (see README, "Building on a real Jazzy system"). -->

  <test_depend>python3-pytest</test_depend>
  <test_depend>ament_flake8</test_depend>
  <test_depend>ament_pep257</test_depend>

  <export>
    <build_type>ament_python</build_type>
  </export>
</package>
