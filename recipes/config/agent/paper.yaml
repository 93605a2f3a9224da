# Paper Table I (TD-MPC2 "5M"-style model, MPPI 3 it / 256 samples / 48 elites / 16 pi-trajs).
name: paper
latent_dim: 512
mlp_dim: 512
mlp_depth: 3
enc_dim: 256
num_enc_layers: 2
simnorm_dim: 8
num_q: 5
num_bins: 101
vmin: -10.0
vmax: 10.0
q_dropout: 0.01
encoder: mlp
batch_size: 512
lr: 3.75e-4
enc_lr_scale: 0.3
grad_clip_norm: 20.0
tau: 0.01
rho: 0.5
buffer_size: 1000000
seed_steps: 5500
discount: 0.99
horizon: 3
iterations: 3
num_samples: 256
num_elites: 48
num_pi_trajs: 16
temperature: 0.5
min_std: 0.05
max_std: 2.0
prior_coef: 0.2
planner_mode: full
# episodic tasks (a failure ends the episode): termination head, see docs/agent.md
episodic: false
termination_coef: 1.0
termination_pos_weight: 1.0
value_terminal_weight: 1.0     # weight of the terminal transitions in the value loss (1: TD-MPC2's)
