# The crop_row env (lecrop_torchrl.envs.make_env); observation = flattened heatmap + previous action.
name: crop_row
scenario: tasks/train_cylinders.yaml
perception: analytic        # analytic | backbone
action_repeat: 1
overrides: {}               # forwarded as keyword arguments to make_env
