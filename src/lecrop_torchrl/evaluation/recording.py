"""One run of a navigation job driven again with the camera on, handing each step to a recorder as plain arrays.

What ``recipes/navigate.py bag=<dir>`` records (the bag writer, :class:`lecrop_torchrl.deploy.bag.SimRunBag`,
sits above this layer and takes the arrays). The run is the job's own: the policy, the seeds and the env are
set up by :func:`~lecrop_torchrl.evaluation.experiments.prepare_job`, as for ``run_job``: it drives the same steps.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

from lecrop_torchrl.evaluation.experiments import Job, prepare_job
from lecrop_torchrl.robot import CONTROL_TIMESTEP

__all__ = ["drive_recorded"]

#: ``on_step(stamp_ns, rgb, pose (x, y, yaw), velocity (v, omega), command (v, omega))``
StepRecorder = Callable[[int, np.ndarray, np.ndarray, np.ndarray, np.ndarray], None]


def drive_recorded(job: Job, on_step: StepRecorder) -> int:
    """Drive ``job`` under the field protocol with the camera rendered; ``on_step`` gets every control step.

    Per step: the stamp (``(t + 1) * 50 ms`` in nanoseconds), the camera frame the policy saw (224 x 320 x 3
    uint8), the robot's pose and measured velocity before the step, and the filtered command the step sent.
    Returns the number of steps.
    """
    from lecrop_torchrl.evaluation.field_protocol import run_field_protocol

    policy, _, env = prepare_job(job, pixels=True)
    steps = 0

    def record(td) -> None:
        nonlocal steps
        steps += 1
        info = td["info"]
        on_step(int(round(steps * CONTROL_TIMESTEP * 1e9)), td["pixels"].cpu().numpy(),
                info["pose"].cpu().numpy().astype(float), info["velocity"].cpu().numpy().astype(float),
                td["next", "info", "command"].cpu().numpy().astype(float))

    try:
        run_field_protocol(env, policy, max_steps=job.max_steps, on_step=record)
    finally:
        env.close()
    return steps
