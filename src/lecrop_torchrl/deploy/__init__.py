"""The robot-side controller: camera frame in, command out; ONNX export and runtime; ROS 2 bags. No simulator import."""
