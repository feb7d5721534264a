# ReArtNOCS data (configs/reartnocs_assets.yaml), 100 validation images of the seen models, other scenes. Paths relative to this file.
# samert generate configs/reartnocs_data/val_seen.yaml --out out/reartnocs/a_val_seen --workers 2
seed: 2
images: 100
shard_size: 40
models:
  library: ../../assets/models
  split: seen
  unseen_per_category: 1   # the *_03 of each category (assets/models/index.json)
backgrounds:
  library: ../../assets/backgrounds
