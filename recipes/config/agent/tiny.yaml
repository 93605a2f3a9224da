# For tests/CI only: a few hundred steps in seconds.
name: tiny
latent_dim: 32
mlp_dim: 64
mlp_depth: 3
enc_dim: 32
num_enc_layers: 2
simnorm_dim: 8
num_q: 2
num_bins: 51
batch_size: 64
lr: 1.0e-3
buffer_size: 10000
seed_steps: 100
horizon: 3
iterations: 2
num_samples: 64
num_elites: 8
num_pi_trajs: 8
planner_mode: full
# episodic tasks (a failure ends the episode): termination head, see docs/agent.md
episodic: false
termination_coef: 1.0
termination_pos_weight: 1.0
value_terminal_weight: 1.0     # weight of the terminal transitions in the value loss (1: TD-MPC2's)
