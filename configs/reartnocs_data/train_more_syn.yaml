# ReArtNOCS data (configs/reartnocs_more.yaml), 800 training images of the 40 training-only variants (8 a category,
# never a *_03 unseen model) on the bundled synthetic desks. Paths relative to this file. Build the variants first:
# .venv/bin/python assets/make_assets.py --variants 8 --seed 1 --out out/reartnocs/models_more
# samert generate configs/reartnocs_data/train_more_syn.yaml --out out/reartnocs/a_train_more_syn --workers 2
seed: 21
images: 800
shard_size: 40
models:
  library: ../../out/reartnocs/models_more   # every model of it is 'seen' (training only)
  split: seen
  unseen_per_category: 0
backgrounds:
  library: ../../assets/backgrounds
