# ReArtNOCS: the full CPU run (at most an hour) with held-out unseen models. Data and commands:
# docs/reartnocs.md, "The full run". Resumable: run the same command again to continue.
data:
  train: [out/reartnocs/data/full_train]          # 2000 samples of the 7 seen models
  val: [out/reartnocs/data/full_val_seen]         # 100 samples, same models, other scenes
  unseen_models: [laptop_10040, eyeglasses_101287]
  use_manifest_split: true
model:
  num_points: 1024        # M
  max_parts: 8            # K
  width: 0.5
  npoints: [256, 64, 16]
  radii: [0.1, 0.2, 0.4]
  nsamples: [32, 32, 32]
  head_channels: 128
train:
  epochs: 20              # ~1 s a step (batch 16) on 2 shared cores: ~19 epochs of 2000 samples an hour
  lr: 0.001               # Adam (paper)
  batch_size: 16          # paper
  seed: 0
  workers: 2
  jitter: 0.1
  min_points: 64
  shuffle_buffer: 128     # per worker
  weights: [1, 10, 1, 0.5, 1]
  lr_decay_epochs: 8      # halve the learning rate every 8 epochs
  max_steps_per_epoch: 0
  max_minutes: 55         # stop (with a checkpoint) before the hour
  checkpoint_every: 100
  val_batches: 20
  threads: 1              # a dedicated machine: its cores minus the workers
  device: cpu
out: out/reartnocs/runs/full
