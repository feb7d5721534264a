# ReArtNOCS data: 16 test images of the unseen models only on the real UCN desks (../shared/real): real frames with
# generated models composited in, for `reartnocs predict` (docs/reartnocs.md, "The detector"). Paths relative to this file.
# samert generate configs/reartnocs_data/test_unseen_ucn.yaml --out out/reartnocs/a_test_unseen_ucn --workers 2
seed: 4
images: 16
shard_size: 8
models:
  library: ../../assets/models
  split: unseen
  unseen_per_category: 1   # the *_03 of each category (assets/models/index.json)
backgrounds:
  library: ../../../shared/real/backgrounds/ucn_tabletop
  layout: ucn
