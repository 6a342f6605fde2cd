# tf2_msgs/msg/TFMessage alone, for the test venv: ROS 2 Jazzy has no tf2_msgs wheel, and an rclpy
# peer on /tf and /tf_static needs the type (same name, same fields, so the same type hash). With a
# ROS 2 install its real tf2_msgs serves instead.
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
