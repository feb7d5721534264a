# ReArtNOCS with more training models per category (issue 20): the data of configs/reartnocs_assets.yaml plus
# 1600 images of 40 training-only procedural variants (assets/make_assets.py --variants 8: eight a category, drawn
# around the seen models; never a *_03 unseen model). The *_03 models stay held out. Data: docs/reartnocs.md,
# "Commands". The budget is in steps (epochs x max_steps_per_epoch = 12 x 350 = 4200 steps of 16 crops, a cosine
# learning rate over them), sized for one torch thread on a shared 2-core machine within the hour; max_minutes is
# only a safety stop. Resumable. Results: docs/reartnocs.md.
data:
  train: [out/reartnocs/a_train_syn, out/reartnocs/a_train_ucn,           # the ten seen models (2200 images)
          out/reartnocs/a_train_more_syn, out/reartnocs/a_train_more_ucn] # the 40 variants (1600 images)
  val: [out/reartnocs/a_val_seen]             # 100 images, seen models, other scenes
  unseen_models: [box_03, stapler_03, cutter_03, drawer_03, scissors_03]
  use_manifest_split: true
model:
  num_points: 1024        # M
  max_parts: 8            # K
  width: 0.5
  npoints: [256, 64, 16]
  radii: [0.1, 0.2, 0.4]
  nsamples: [32, 32, 32]
  head_channels: 128
  frame: desk             # crops turned into the desk frame (z up along the labels' desk_plane normal)
  mirror_nocs: true       # handedness-free NOCS loss; the poses resolve the mirror (docs/reartnocs.md)
train:
  epochs: 12              # x max_steps_per_epoch: the budget, 4200 steps of 16 crops (67,200 crops)
  max_steps_per_epoch: 350  # each "epoch" reads 350 batches from that epoch's permutation of the shards
  lr: 0.001               # Adam (paper)
  lr_schedule: cosine     # 0.001 -> 0 along half a cosine over the 4200 steps
  lr_decay_epochs: 0
  batch_size: 16          # paper
  seed: 0
  workers: 1              # one loader process
  jitter: 0.1
  min_points: 64
  shuffle_buffer: 128     # per worker
  weights: [1, 10, 1, 0.5, 1]
  type_ce: true           # the joint type term adds cross-entropy to 1 - IoU (docs/reartnocs.md)
  max_minutes: 52         # a safety stop only (checkpoint, resumable): the budget is the steps
  checkpoint_every: 100
  val_batches: 10
  threads: 1              # one torch thread (the detector trains on the other core)
  device: cpu
out: out/reartnocs/runs/more
