# Sized for a 2-core CPU: smaller networks and batch, paper's MPPI settings and horizon.
name: cpu
latent_dim: 128
mlp_dim: 256
mlp_depth: 3
enc_dim: 128
num_enc_layers: 2
simnorm_dim: 8
num_q: 5
num_bins: 101
q_dropout: 0.01
encoder: mlp
batch_size: 256
lr: 3.75e-4
buffer_size: 100000
seed_steps: 1000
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
