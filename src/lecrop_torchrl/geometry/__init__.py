"""Camera model and row-keypoint geometry, shared by the simulator and perception."""

from lecrop_torchrl.geometry.camera import CameraModel, project
from lecrop_torchrl.geometry.keypoints import (
    CHANNELS,
    keypoints_from_pose,
    pose_from_keypoints,
    row_keypoints,
)

__all__ = ["CHANNELS", "CameraModel", "keypoints_from_pose", "pose_from_keypoints", "project", "row_keypoints"]
