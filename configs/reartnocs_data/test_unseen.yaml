# ReArtNOCS data (configs/reartnocs_assets.yaml), 160 test images of the unseen models only. Paths relative to this file.
# samert generate configs/reartnocs_data/test_unseen.yaml --out out/reartnocs/a_test_unseen --workers 2
seed: 3
images: 160
shard_size: 40
models:
  library: ../../assets/models
  split: unseen
  unseen_per_category: 1   # the *_03 of each category (assets/models/index.json)
backgrounds:
  library: ../../assets/backgrounds
