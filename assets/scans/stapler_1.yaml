# The real scan stapler_1 (../shared/real/scans/stapler_1) made articulated through FAOM, as
# docs/faom.md's walkthrough does it: built by assets/scan_models.py into
# assets/models/stapler/stapler_scan/. A mini stapler (6.3 cm long): its top (magazine and arm
# together) is the moving part, on the hinge at its back end.
kind: articulated
id: stapler_scan
scan: stapler_1
category: stapler
split: unseen        # docs/assets.md: the real scan is the held-out test of the procedural staplers
description: "real scan of a mini desk stapler (stapler_1), its top on the hinge at the back, 6.3 cm"
frame: {flip_x: true}          # `faom frame --flip-x`: the proposed front was the hinge end
parts:
- {name: base_link, semantic: base}
- {name: link1, semantic: arm}
segmentation:
  default: base_link
  steps:                       # `faom segment --part link1 --polygon right ... --view-size 320`
  - op: polygon
    part: link1
    view: right
    view_size: 320
    points: [[30, 120], [260, 70], [290, 135], [262, 142], [262, 194], [160, 194], [148, 168], [132, 153],
             [42, 170], [30, 170]]
joints:                        # the annotator's first guess, SCAN frame (metres): the hinge line
- name: hinge                  # clicked at the back end, along the scan's -y; opening 1.2 rad
  type: revolute
  parent: base_link
  child: link1
  origin: [-0.027, 0.0, -0.001]
  axis: [0.0, -1.0, 0.0]
  limits: [0.0, 1.2]
