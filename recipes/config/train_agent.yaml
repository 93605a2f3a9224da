# python recipes/train_agent.py env=dmc task=cartpole-balance agent=cpu
defaults:
  - agent: cpu
  - env: dmc
  - _self_

task: cartpole-balance      # dm_control "<domain>-<task>" (env=dmc); only names the run for env=crop_row
seed: 1
steps: 20000                # env steps = env.step calls (TD-MPC2's and TorchRL's count; the simulator
                            # makes env.action_repeat control steps per env step, inside DMControlEnv)
eval_every: 1000            # env steps
eval_episodes: 5            # planned together in one batched planner call per step
eval_max_steps: 1000        # env steps per eval episode at most
eval_overrides: {}          # crop_row: scenario fields of the evaluation (and keep_best's) world only, e.g.
                            # +eval_overrides.terrain={roughness:0.01,bump_height:0.03}: a validation world
checkpoint_every: 2000      # env steps; ${out}/checkpoint.pt is written atomically at the first episode end
                            # after every checkpoint_every steps (and at the last step): resumes exactly
keep_best: false            # also write ${out}/best.pt at each eval that ties or beats the best so far of its window
keep_best_since: null       # keep_best's window: evaluations after this env step (null: a resumed phase's own, else
                            # this run's start: a new phase never re-selects the weights it started from)
save_buffer: true           # true: the replay buffer in the checkpoint (an exact resume, on this machine); replay: only
                            # each episode's env generator states and actions, re-driven into the buffer at resume
                            # (MBs instead of GBs: a checkpoint that can travel with the weights); false: no buffer
buffer_storage: memory      # memory | memmap (files under ${out}/buffer; for 13442-float observations)
buffer_dtype: float32       # float32 | float16 | bfloat16: the observations' dtype in the buffer (and its checkpoint);
                            # float16 halves both (cast back to float32 when sampled)
resume: null                # path to a checkpoint.pt to continue
resume_buffer: true         # load the checkpoint's replay buffer (false: begin with an empty one, as a new phase
                            # on other heatmaps does; the weights, optimisers and counters still resume)
utd: 1                      # updates per agent step after seeding
collector:                  # how transitions are collected (TorchRL collectors)
  kind: sync                # sync: torchrl.collectors.Collector in this process; ray: a RayCollector of `workers`
                            # remote Collectors, one env each, stepped in lockstep (one batch = one step of each)
  workers: 2                # kind=ray: envs / Ray actors (1 CPU each); env seeds seed, seed + 1, ...
  address: null             # kind=ray: a Ray cluster's address; null starts a local cluster with `workers` CPUs
  worker_memory_gb: 2.0     # kind=ray: memory reserved per actor
seed_drift: 0.0             # 0: uniform random seed actions (TorchRL's); > 0: a per-episode action bias
                            # ~ U(+-seed_drift) (fraction of the half range) plus N(0, 0.3) noise
pretrain_updates: null      # updates when seeding ends (default: agent.seed_steps, as TD-MPC2)
bf16: false                 # the planner's bf16 weight snapshot, the update under bf16 autocast (for CPUs with AMX /
                            # AVX512-BF16; warns where bf16 is emulated, which is slower than fp32)
threads: 1                  # torch threads
keep_freed_memory: true     # glibc keeps freed heap memory (lecrop_torchrl.allocator): an update on 13442-float heatmap
                            # observations faster (fewer page faults); the process's RSS stays at its peak
logger: csv                 # csv | tensorboard | wandb (offline)
progress: true
stop_before_update: false   # end right after the final checkpoint (used by resume tests)
out: outputs/train_agent/${env.name}-${task}-${agent.name}-s${seed}

hydra:
  run:
    dir: ${out}
  output_subdir: null
  job:
    chdir: false
