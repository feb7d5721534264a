"""reart-data core: cameras, RGB-D frames, articulated models, the headless renderer, labels, shards.

Units and frames: metres and radians everywhere; camera frames in the OpenCV convention
(x right, y down, z forward); a 4x4 transform ``T_a_b`` maps points in frame b to frame a.
"""

__version__ = "0.1.0"
