# Any dm_control suite task by name (top-level `task=<domain>-<task>`), state observations.
name: dmc
action_repeat: 2            # TD-MPC2's setting for DMControl
