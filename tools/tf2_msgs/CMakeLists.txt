# A minimal tf2_msgs (only tf2_msgs/msg/TFMessage, the same definition as Jazzy's) for
# machines whose ROS comes from pip wheels that lack tf2_msgs. `make setup` builds it into
# the venv only when `import tf2_msgs.msg` fails; a real Jazzy system uses its own package
# (COLCON_IGNORE keeps colcon from ever building this one there).
cmake_minimum_required(VERSION 3.8)
project(tf2_msgs)

find_package(ament_cmake REQUIRED)
find_package(rosidl_default_generators REQUIRED)
find_package(geometry_msgs REQUIRED)

rosidl_generate_interfaces(${PROJECT_NAME}
  "msg/TFMessage.msg"
  DEPENDENCIES geometry_msgs
)

ament_export_dependencies(rosidl_default_runtime)
ament_package()
