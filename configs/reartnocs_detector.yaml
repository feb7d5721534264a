# ReArtNOCS's RGB-D detector (RetinaNet on colour, depth and normals; reartnocs/detector.py) on the
# samert data of the bundled assets (docs/reartnocs.md, "Commands": the same four datasets as
# configs/reartnocs_assets.yaml). The budget is in steps; resumable (reartnocs train-detector again).
#   .venv/bin/reartnocs train-detector configs/reartnocs_detector.yaml
data:
  train: [out/reartnocs/a_train_syn, out/reartnocs/a_train_ucn]  # 2200 images of the seen models
  val: [out/reartnocs/a_val_seen]   # AP at IoU 0.5 per category after the last step (OUT/val.json)
  categories: []                    # empty: the training labels' categories, sorted (box, cutter, drawer, scissors, stapler)
  min_visible_px: 1                 # ground truths with fewer visible pixels are not trained on
model:
  inputs: [rgb, depth, normals]     # 3 + 2 (depth / depth_scale_m, valid) + 3 channels
  image_width: 320                  # 640x480 frames are resized to 320x240 (one factor for both axes)
  depth_scale_m: 2.0                # the depth channel is metres / 2
  width: 8                          # backbone channels 8, 16, 32, 64, 128 (strides 2-32)
  fpn_channels: 64                  # P3-P5 (strides 8, 16, 32)
  head_convs: 2
  anchor_sizes: [20, 40, 80]        # per level, pixels of the resized input (x scales: 20-127 px)
  anchor_scales: [1.0, 1.26, 1.59]
  anchor_ratios: [0.5, 1.0, 2.0]    # height / width
train:
  steps: 3000                       # the budget: 3000 batches of 8 (~11 passes over the 2200 images)
  batch_size: 8
  lr: 0.001                         # AdamW
  weight_decay: 0.0001
  lr_drop_steps: [2400]             # x0.1 for the last fifth
  seed: 0
  workers: 1                        # one loader process decodes and resizes the next batch
  flip: true                        # random left-right flips
  cache: false
  focal_alpha: 0.25
  focal_gamma: 2.0
  box_weight: 1.0
  checkpoint_every: 200
  log_every: 50
  max_minutes: 60                   # a safety stop only (checkpoint, resumable): the budget is the steps
  threads: 1                        # torch threads: the rest of the 2 cores
  device: cpu
test:
  score_threshold: 0.05             # detections kept for AP (reartnocs eval/predict pose those >= --min-score)
  nms_iou: 0.5                      # per category
  max_detections: 50
  topk: 1000                        # best anchors per level before NMS
out: out/reartnocs/runs/detector
