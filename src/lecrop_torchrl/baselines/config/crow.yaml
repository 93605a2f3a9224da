# G3 CROW-style LiDAR row tracking (src/lecrop_torchrl/baselines/crow.py); values in docs/baselines.md.
row_spacing: 0.75          # m, known row spacing
v_target: 0.9              # m/s
seed: 0                    # odometry / range noise and RANSAC streams (re-derived per episode)
range_noise: 0.02          # m, 1 sigma (Livox Mid-360 class)
min_height: 0.1            # m above the ground: lower hits are ground, not plants
window: {x_min: -1.5, length: 3.0, width: 3.0, voxel: 0.04}   # 3 x 3 m around the robot (robot frame)
gate: 0.2                  # m, points this close to a predicted row line are that row's candidates
min_extent: 1.0            # m, a fitted row must span this much along x
outer_rows: true           # a side whose own row is not found tries the next row out (1.5 spacings from the lane centre)
ransac: {iterations: 64, threshold: 0.06, max_slope: 0.6, min_inliers: 10}
odometry_noise: {scale_sigma: 0.01, wheel_noise: 0.05, gyro_bias_sigma: 0.003, gyro_bias_walk: 0.0001, gyro_noise: 0.005}
controller:
  horizon: 30
  iterations: 3
  damping: 0.001
  weights: {q_y: 10.0, q_psi: 8.0, r_w: 0.2, r_dw: 5.0, terminal: 5.0}   # the tuned G1 weights (cfpp.yaml)
