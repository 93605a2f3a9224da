# written by recipes/calibrate_surrogate.py: surrogate parameters per stage
stages:
  cylinders:
    diffuse_weight: 0.25
    evidence_scale: 0.3
    floor: 0.05
    jitter: 0.8
    jitter_gain: 2.0
    occlusion_weight: 0.8
    pixel_noise: 0.08
    sigma_gain: 0.2
    sigma_outer: 9.0
    sigma_sharp: 0.8
    vp_diffuse: 1.0
    vp_jitter_gain: 0.0
  flowering:
    diffuse_weight: 0.0
    evidence_scale: 0.5
    floor: 0.005
    jitter: 0.4
    jitter_gain: 2.0
    occlusion_weight: 0.4
    pixel_noise: 0.08
    sigma_gain: 0.5
    sigma_outer: 3.0
    sigma_sharp: 1.3
    vp_diffuse: 1.0
    vp_jitter_gain: 0.0
  harvested:
    diffuse_weight: 0.0
    evidence_scale: 0.7
    floor: 0.005
    jitter: 0.45
    jitter_gain: 2.0
    occlusion_weight: 0.0
    pixel_noise: 0.08
    sigma_gain: 0.35
    sigma_outer: 4.0
    sigma_sharp: 2.0
    vp_diffuse: 3.0
    vp_jitter_gain: 0.0
