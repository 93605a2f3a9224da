# recipes/train_lecropfollow.py: the shipped LeCropFollow agent from nothing (the backbone ships separately).
seed: 1
out: outputs/train_agent/lecropfollow-s${seed}
ship_to: checkpoints/lecropfollow     # null: do not ship
resume: false                         # true: go on from <out>/checkpoint.pt, in whichever phase it was taken
threads: 2                            # torch threads of both phases (1 when another heavy job shares the 2 cores)
overrides: []                         # train_agent overrides of both phases, e.g. a training world with lanes that
                                      # lose both rows: 'overrides=["+env.overrides.random_gaps={per_100m: 4.0,
                                      # length: [1.0, 6.0], both_rows: 0.5}"]' (then also in the eval world)
# phase 1: analytic heatmaps (cheap, and what the early agent learns fastest from), train_agent overrides
pretrain: [env.perception=analytic, steps=600, eval_every=300, eval_max_steps=300, keep_best=false]
carry_buffer: false                   # phase 2 keeps filling phase 1's replay buffer (in memory) instead of an empty one
# phase 2: resume on the frozen backbone's heatmaps; best.pt = best training-world eval of this phase
finetune: [env.perception=backbone, steps=1400, eval_every=200, eval_max_steps=300, keep_best=true]

