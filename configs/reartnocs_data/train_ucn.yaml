# ReArtNOCS data (configs/reartnocs_assets.yaml), 1000 training images of the seen models on the real UCN desks (../shared/real). Paths relative to this file.
# samert generate configs/reartnocs_data/train_ucn.yaml --out out/reartnocs/a_train_ucn --workers 2
seed: 11
images: 1000
shard_size: 40
models:
  library: ../../assets/models
  split: seen
  unseen_per_category: 1   # the *_03 of each category (assets/models/index.json)
backgrounds:
  library: ../../../shared/real/backgrounds/ucn_tabletop
  layout: ucn
