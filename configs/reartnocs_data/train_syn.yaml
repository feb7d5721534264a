# ReArtNOCS data (configs/reartnocs_assets.yaml), 1200 training images of the seen models on the bundled synthetic desks. Paths relative to this file.
# samert generate configs/reartnocs_data/train_syn.yaml --out out/reartnocs/a_train_syn --workers 2
seed: 1
images: 1200
shard_size: 40
models:
  library: ../../assets/models
  split: seen
  unseen_per_category: 1   # the *_03 of each category (assets/models/index.json)
backgrounds:
  library: ../../assets/backgrounds
