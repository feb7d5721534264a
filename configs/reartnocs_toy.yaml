# ReArtNOCS: the short CPU run (a few minutes) on the toy data of samert.toy_data.
# Make the data first (docs/reartnocs.md), then: python -m reartnocs train configs/reartnocs_toy.yaml
data:
  train: [out/reartnocs/data/train]        # 240 samples, 7 seen models
  val: [out/reartnocs/data/val_seen]       # 30 samples of the same models (other scenes)
  unseen_models: [laptop_10040, eyeglasses_101287]   # never trained on (also in the manifest's split)
  use_manifest_split: true
model:
  num_points: 1024        # M
  max_parts: 8            # K (table_drawers_32052 has 8 parts)
  width: 0.5              # PointNet++ channel multiplier
  npoints: [256, 64, 16]  # set abstraction centres (a 4th level groups all)
  radii: [0.1, 0.2, 0.4]  # ball radii, in the crop normalised to the unit ball
  nsamples: [32, 32, 32]
  head_channels: 128
  frame: desk             # crops in the desk frame (docs/reartnocs.md)
  mirror_nocs: true       # handedness-free NOCS
train:
  epochs: 40
  lr: 0.001               # Adam, as the paper
  batch_size: 16          # as the paper
  seed: 0
  workers: 2
  jitter: 0.1             # GT box jitter (stands in for RetinaNet)
  min_points: 64
  shuffle_buffer: 64      # per worker; a buffer near the epoch size delays every epoch's first batch
  weights: [1, 10, 1, 0.5, 1]   # seg, nocs, loc, axis, type (the paper's)
  lr_decay_epochs: 0
  max_steps_per_epoch: 0
  max_minutes: 5          # stop with a checkpoint after 5 minutes (resume by running again)
  checkpoint_every: 50
  val_batches: 10
  threads: 1
  device: cpu
out: out/reartnocs/runs/toy
