# The main job on the bundled assets (make demo). Paths relative to this file.
seed: 0
images: 48
shard_size: 16
models:
  library: ../assets/models
  split: all            # every bundled model: the procedural ones and the real-scan stapler and scissors
  unseen_per_category: 1
backgrounds:
  library: ../assets/backgrounds
placement:
  objects_per_image: [3, 5]
  images_per_arrangement: 4
distractors:            # real scanned desk clutter (cup, marker, glue, soap, remote, clamp) beside them
  library: ../assets/distractors
  count: [1, 3]
noise:
  enabled: true
