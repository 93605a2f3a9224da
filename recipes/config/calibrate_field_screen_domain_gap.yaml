# A field screen of CF++ on the dense low canopy through a backbone that never saw a canopy (the plain worlds'
# checkpoints/rowfollownet_clean): the paper's CF++ ran the public CropFollow++ checkpoint, trained on other fields,
# not on the field it was tested in.
#   python recipes/calibrate_field.py --config-name calibrate_field_screen_domain_gap
defaults:
  - calibrate_field_screen
  - _self_

methods: [cfpp]
gap_runs: 0
backbone: checkpoints/rowfollownet_clean
out: outputs/calibration_screen_domain_gap
levels:
  - name: dense_low_1.4_plain_backbone
    overrides:
      canopy: {closure: 1.4, leaves_per_plant: 4, height: [0.3, 0.9], droop_deg: 25.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
  - name: canopy_1.0_plain_backbone
    overrides:
      canopy: {closure: 1.0}
      light: {ambient: 0.3, diffuse: 0.4, sun: 0.5, exposure_target: 0.45}
