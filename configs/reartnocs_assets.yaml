# ReArtNOCS on `samert generate` data of the bundled assets (15 models, 5 categories; the *_03 of
# each category is unseen, from assets/models/index.json, held out through the manifests' split).
# Data: the samert jobs in configs/reartnocs_data/ (docs/reartnocs.md, "Commands"). The budget is
# steps: 18 x 350 = 6300 (81 minutes on 2 threads of a shared 2-core machine); resumable.
# Results: docs/reartnocs.md, "The runs on the bundled assets".
data:
  train: [out/reartnocs/a_train_syn, out/reartnocs/a_train_ucn]  # 1200 synthetic-desk + 1000 UCN-desk images, seen models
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
  epochs: 18              # x max_steps_per_epoch = the budget in steps
  lr: 0.001               # Adam (paper)
  batch_size: 16          # paper
  seed: 0
  workers: 1              # one loader process keeps up with a step (~210 crops/s)
  jitter: 0.1
  min_points: 64
  shuffle_buffer: 128     # per worker
  weights: [1, 10, 1, 0.5, 1]
  type_ce: true           # the joint type term adds cross-entropy to 1 - IoU (docs/reartnocs.md)
  lr_decay_epochs: 6      # halve the learning rate every 6 epochs
  max_steps_per_epoch: 350
  max_minutes: 60         # a safety stop only (a checkpoint): run `train` again to finish the steps
  checkpoint_every: 100
  val_batches: 10
  threads: 2              # torch threads: the rest of the 2 cores
  device: cpu
out: out/reartnocs/runs/assets_steps
