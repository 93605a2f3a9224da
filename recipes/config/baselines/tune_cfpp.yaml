# Grid for `python recipes/tune_baseline.py method=cfpp`
# (field_flowering, 3 short runs per combination; see docs/baselines.md).
reference.smoothing: [0.0, 0.5, 0.75]
controller.weights:
  - {q_y: 20.0, q_psi: 4.0, r_w: 0.2, r_dw: 2.0, terminal: 5.0}
  - {q_y: 10.0, q_psi: 8.0, r_w: 0.2, r_dw: 5.0, terminal: 5.0}
  - {q_y: 5.0, q_psi: 10.0, r_w: 0.5, r_dw: 10.0, terminal: 5.0}
