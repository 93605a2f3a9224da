"""A ROS 2 node around the LeCropFollow controller: camera images in, ``/cmd_vel`` out.

Not exercised by the test suite (rclpy comes with a ROS 2 install, not from PyPI); the suite compiles this file
and checks that it calls only the tested :class:`lecrop_torchrl.deploy.Controller` API (``step``, ``reset``).

    source /opt/ros/humble/setup.bash
    python examples/ros2_node.py --ros-args -r image:=/camera/image_raw -p runtime:=onnx -p onnx_dir:=outputs/onnx

Subscribes to ``image`` (``sensor_msgs/Image``, rgb8 or bgr8), publishes ``cmd_vel`` (``geometry_msgs/Twist``)
at the camera's rate, at most every ``period_s`` (0.05 s: the paper's 20 Hz). A service-free reset: publishing
anything on ``reset`` drops the controller's warm start (e.g. after the operator re-centres the robot).
"""

from __future__ import annotations

import numpy as np
import rclpy
from geometry_msgs.msg import Twist
from rclpy.node import Node
from sensor_msgs.msg import Image
from std_msgs.msg import Empty

from lecrop_torchrl.deploy import Controller


class LeCropFollowNode(Node):
    def __init__(self) -> None:
        super().__init__("lecropfollow")
        runtime = self.declare_parameter("runtime", "torch").value
        onnx_dir = self.declare_parameter("onnx_dir", "").value or None
        mode = self.declare_parameter("mode", "full").value
        self.period_ns = int(self.declare_parameter("period_s", 0.05).value * 1e9)
        self.controller = Controller(mode=mode, runtime=runtime, onnx_dir=onnx_dir, threads=2)
        self.last_ns: int | None = None
        self.cmd_pub = self.create_publisher(Twist, "cmd_vel", 1)
        # depth 1: when planning falls behind, the newest frame is the one to plan on
        self.create_subscription(Image, "image", self.on_image, 1)
        self.create_subscription(Empty, "reset", self.on_reset, 1)

    def on_image(self, msg: Image) -> None:
        stamp = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        if self.last_ns is not None and stamp - self.last_ns < self.period_ns * 0.999:
            return
        if msg.encoding not in ("rgb8", "bgr8"):
            self.get_logger().error(f"image encoding {msg.encoding!r}: expected rgb8 or bgr8")
            return
        rows = np.frombuffer(msg.data, np.uint8).reshape(msg.height, msg.step)
        rgb = rows[:, : msg.width * 3].reshape(msg.height, msg.width, 3)
        if msg.encoding == "bgr8":
            rgb = rgb[..., ::-1]
        if self.last_ns is not None and stamp < self.last_ns:  # the clock jumped back (bag loop, sim reset)
            self.controller.reset()
        step = self.controller.step(np.ascontiguousarray(rgb), stamp)
        self.last_ns = stamp
        cmd = Twist()
        cmd.linear.x = step.v
        cmd.angular.z = step.omega
        self.cmd_pub.publish(cmd)
        total_ms = 1e3 * sum(step.timings.values())
        self.get_logger().debug(f"v {step.v:.2f} m/s, omega {step.omega:+.2f} rad/s, {total_ms:.0f} ms")

    def on_reset(self, _msg: Empty) -> None:
        self.controller.reset()
        self.last_ns = None


def main() -> None:
    rclpy.init()
    node = LeCropFollowNode()
    try:
        rclpy.spin(node)
    finally:
        node.destroy_node()
        rclpy.shutdown()


if __name__ == "__main__":
    main()
