# The real scan scissors (../shared/real/scans/scissors) made articulated through FAOM: built by
# assets/scan_models.py into assets/models/scissors/scissors_scan/.
#
# The scan is ONE closed pair of scissors: a surface over the outside only. Where the blades lie
# on each other the scanner saw the top face of the upper blade and the bottom face of the lower
# one, never the faces in between; the two plastic handles are separate rings, each seen whole.
# So the split is: a cut plane at the blades' mid-height (canonical z = 0.1 mm, between the two
# blade faces 2.3 mm above and below) gives the upper blade its top skin and the lower blade its
# bottom skin; a polygon in the top view around each handle ring gives each ring, whole, to its
# blade. Which ring belongs to the upper blade is seen in the top view: the left ring's shank
# lies over the pivot screw (docs/assets.md). Near the pivot the shanks are split by the plane
# too (top half with the upper blade), except the pivot screw's head, which goes whole with the
# root blade as its pin (the bore of the upper blade turns about it: what lets FAOM's refine find
# the pivot; without it refine moved the line 19 mm off the screw). Opened, a blade shows its underside as the back face of
# the other blade's skin (the faces between the blades were never scanned).
kind: articulated
id: scissors_scan
scan: scissors
category: scissors
seed_category: scissor
split: seen          # docs/assets.md: the real scan trains with the procedural scissors
description: "real scan of office scissors with grey-yellow handles (scissors), two blades on their pivot screw, 20 cm"
frame: {}                      # the proposed frame is right: x to the tips, z up (the pin)
parts:
- {name: link1, semantic: blade}      # the lower blade and the right ring (root)
- {name: link2, semantic: blade_b}    # the upper blade and the left ring
segmentation:
  default: link1
  steps:
  - {op: plane, frame: canonical, part: link2, origin: [0.0, 0.0, 0.0001], normal: [0.0, 0.0, 1.0]}
  - op: polygon                # the right ring and its shank, down to above the pivot
    part: link1
    view: top
    view_size: 960
    points: [[488, 40], [670, 40], [670, 360], [600, 445], [555, 445], [535, 400], [520, 355], [505, 320],
             [492, 250], [485, 160]]
  - op: polygon                # the left ring and its shank, down to above the pivot
    part: link2
    view: top
    view_size: 960
    points: [[280, 40], [488, 40], [485, 160], [492, 250], [505, 320], [520, 355], [535, 400], [545, 445],
             [450, 470], [280, 470]]
  - op: polygon                # the pivot screw's head (4.4 mm radius) goes with the root blade: the pin
    part: link1                # of link1 through a bore of link2, the only contact the scan has at the pivot
    view: top
    view_size: 960
    points: [[559.5, 500.0], [554.2, 512.7], [541.5, 518.0], [528.8, 512.7], [523.5, 500.0], [528.8, 487.3],
             [541.5, 482.0], [554.2, 487.3]]
joints:                        # the annotator's first guess, SCAN frame (metres): the pivot screw's
- name: pivot                  # centre clicked in the top view, the axis straight up
  type: revolute
  parent: link1
  child: link2
  origin: [0.029, 0.043, 0.008]
  axis: [0.0, 0.0, 1.0]
  limits: [0.0, 1.0]
