# written by recipes/calibrate_surrogate.py: surrogate parameters per stage
stages:
  cylinders:
    diffuse_weight: 0.679
    evidence_scale: 0.781
    floor: 0.006
    jitter: 2.017
    jitter_gain: 0.235
    occlusion_weight: 0.793
    pixel_noise: 0.08
    sigma_gain: 0.213
    sigma_outer: 3.887
    sigma_sharp: 1.408
    vp_diffuse: 1.005
    vp_jitter: 0.488
    vp_jitter_gain: 2.236
  flowering:
    diffuse_weight: 0.025
    evidence_scale: 0.571
    floor: 0.012
    jitter: 0.59
    jitter_gain: 1.048
    occlusion_weight: 0.006
    pixel_noise: 0.08
    sigma_gain: 0.347
    sigma_outer: 2.005
    sigma_sharp: 1.445
    vp_diffuse: 1.006
    vp_jitter: 0.288
    vp_jitter_gain: 1.027
  harvested:
    diffuse_weight: 0.382
    evidence_scale: 0.995
    floor: 0.005
    jitter: 0.577
    jitter_gain: 1.971
    occlusion_weight: 0.306
    pixel_noise: 0.08
    sigma_gain: 0.991
    sigma_outer: 2.315
    sigma_sharp: 1.197
    vp_diffuse: 1.006
    vp_jitter: 0.314
    vp_jitter_gain: 2.024
