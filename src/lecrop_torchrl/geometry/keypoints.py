"""Row keypoint geometry: pose -> image keypoints and back (the camera model is :mod:`~lecrop_torchrl.geometry.camera`).

Keypoints follow CropFollow++: the *vanishing point* (VP) of the row direction, and the intercepts of the
left and right row lines with the image bottom edge. Image coordinates are continuous pixels of the camera
image, ``u`` to the right and ``v`` down, origin at the top-left corner, principal point at the centre.

Lane frame: ``x`` along the travel direction, ``y`` to the robot's left, ``z`` up, origin on the lane centre
line at ground level. ``offset`` is the robot centre's lateral position (+ left), ``heading`` its yaw
relative to the row (+ counter-clockwise, i.e. turned left). The inverse (:func:`pose_from_keypoints`)
assumes flat ground and the nominal camera mount, as a keypoint-based controller must.
"""

from __future__ import annotations

import math

import numpy as np

from lecrop_torchrl.geometry.camera import CameraModel, project

VP, LEFT, RIGHT = 0, 1, 2
CHANNELS = ("vanishing_point", "left_row", "right_row")


def row_keypoints(cam_pos: np.ndarray, cam_rot: np.ndarray, row_y: np.ndarray, cam: CameraModel) -> np.ndarray:
    """Keypoints [1 + len(row_y), 2]: the VP, then the bottom-edge intercept of each ground row line ``y``."""
    d = cam_rot.T @ np.array([1.0, 0.0, 0.0])  # row direction in camera coordinates
    vp = np.array([cam.width / 2 + cam.focal * d[0] / d[2], cam.height / 2 + cam.focal * d[1] / d[2]])
    ys = np.atleast_1d(np.asarray(row_y, float))
    # A point on each row line 1 m ahead of the camera; each projected line joins it to the VP.
    near = project(np.stack([np.full_like(ys, cam_pos[0] + 1.0), ys, np.zeros_like(ys)], 1), cam_pos, cam_rot, cam)
    dv = near[:, 1] - vp[1]
    t = np.where(np.abs(dv) > 1e-9, (cam.bottom_v - vp[1]) / np.where(np.abs(dv) > 1e-9, dv, 1.0), 0.0)
    return np.concatenate([vp[None], vp + t[:, None] * (near - vp)])


def keypoints_from_pose(offset: float, heading: float, row_spacing: float, cam: CameraModel = CameraModel()) -> np.ndarray:
    """The three keypoints [3,2] (VP, left, right) seen from a pose on flat ground with the nominal mount."""
    rot = cam.rotation(heading)
    pos = cam.position(offset, heading)
    return row_keypoints(pos, rot, np.array([row_spacing / 2, -row_spacing / 2]), cam)


def pose_from_keypoints(keypoints: np.ndarray, row_spacing: float, cam: CameraModel = CameraModel(),
                        use: str = "both") -> tuple[float, float]:
    """Heading (rad) and lateral offset (m) from keypoints [3,2] (VP, left, right), flat ground assumed.

    The VP gives the heading (and camera pitch); each bottom intercept, back-projected to the ground, gives
    the lateral distance to its row. ``use`` = "both" averages the lane-centre estimates of the two rows,
    "left"/"right" trusts one row and the known row spacing.
    """
    kp = np.asarray(keypoints, float)
    f = cam.focal
    # VP ray in camera coordinates; the row direction has zero lane-z, which fixes pitch, then yaw.
    ray = np.array([(kp[VP, 0] - cam.width / 2) / f, (kp[VP, 1] - cam.height / 2) / f, 1.0])
    pitch = math.atan((cam.height / 2 - kp[VP, 1]) / f)  # VP above the centre row: camera pitched down
    heading = math.atan(ray[0] * math.cos(pitch))  # turned left: the VP moves right
    rot = cam.rotation(heading, pitch=pitch)
    estimates = {}
    for name, idx, sign in (("left", LEFT, 1.0), ("right", RIGHT, -1.0)):
        r_cam = np.array([(kp[idx, 0] - cam.width / 2) / f, (kp[idx, 1] - cam.height / 2) / f, 1.0])
        r_lane = rot @ r_cam
        if r_lane[2] >= -1e-9:
            continue  # the ray does not reach the ground
        t = cam.mount_height / -r_lane[2]
        y_rel = t * r_lane[1]  # row line lateral position relative to the camera
        cam_y = sign * row_spacing / 2 - y_rel  # camera lateral position in the lane
        estimates[name] = cam_y - cam.mount_x * math.sin(heading)
    if use != "both":
        estimates = {k: v for k, v in estimates.items() if k == use}
    if not estimates:
        return heading, float("nan")
    return heading, float(np.mean(list(estimates.values())))
