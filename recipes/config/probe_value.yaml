# recipes/probe_value.py: is the realised return in what the agent sees? Its Q beside fresh ridge readouts.
checkpoint: null            # null: the shipped agent (checkpoints/lecropfollow/agent.pt)
perception: null            # null: the heatmaps of the checkpoint's own training world (its config); analytic | backbone
episodes: 24                # the agent's own episodes in its training world (deterministic planner), failures included
batch: 4                    # envs stepped together (one batched planner call per step)
max_steps: 600              # per episode; a cut episode's steps count only where the discount to the cut is <= 5 %
overrides: null             # scenario fields on the probe's world, e.g. failure-rich starts:
                            # 'overrides={start: {lane: center, offset: [-0.2, 0.2], heading: [-25, 25]}}'
features: [latent_action, pose, latent_pose]   # readouts: [h(o), a] | ground-truth offset and heading | both
out: null                   # a JSON path for the scores and their provenance
seed: 30000                 # the episodes' seeds start here (the training loop's evaluations use seed + 10 000)
threads: 2

defaults:
  - _self_
  - override hydra/job_logging: stdout

hydra:
  run:
    dir: .
  output_subdir: null
  job:
    chdir: false
