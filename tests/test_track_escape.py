"""The first frame's fit leaves a local minimum (reart_data.track.fit: ModelFitter.escape).

On the semi-real red-kitchen sequence of 30 frames every 2nd (tests/test_track.py), clicks 15 px
off (seed 0) lead the ICP to a base tilted 2.7 deg with the lid turned 2.6 deg against it: the
parts' union explains the depth almost as well as the right pose (inlier share 0.987 against
0.999), so the fit is wrong and not said to be poor. The nudged restarts find the right fit, which
explains the frame better by the fit's own measure. (Right first fits stay right: the 5 px and
15 px sequences of tests/test_track.py run through it.)"""

from __future__ import annotations

import pytest
from test_track import BOX, frame_errors, perturbed, semi_real

pytestmark = pytest.mark.real


@pytest.mark.slow
def test_first_fit_escapes_a_base_tilted_against_the_lid(real_data):
    from reart_data.model import ArticulatedModel
    from reart_data.track import FitSettings, ModelFitter, coarse_pose

    data = semi_real(str(real_data), n_frames=30, stride=2)
    frame = data.frames[0]
    model = ArticulatedModel.from_urdf(BOX)
    stuck = ModelFitter(model, settings=FitSettings(escape_deg=0.0))
    fitter = ModelFitter(model)
    T0 = coarse_pose(frame, perturbed(data.clicks_px, 15.0, seed=0), data.clicks_model)
    before = stuck.fit_start(frame, T0)
    after = fitter.escape(frame, before)      # what fit_start does last
    e0, e1 = (frame_errors(fitter, f.T_cam_model, f.q, data, 0) for f in (before, after))
    print(f"\nTRACK escape 15px seed 0: before {max(e0['rot']):.2f} deg / {max(e0['tra']):.1f} mm, joint "
          f"{e0['joint']:.2f} deg, inliers {before.inlier_share:.3f}, poor {before.poor}; after "
          f"{max(e1['rot']):.2f} deg / {max(e1['tra']):.1f} mm, joint {e1['joint']:.2f} deg, inliers "
          f"{after.inlier_share:.3f}, poor {after.poor}")
    assert e1["ok"] and not after.poor, (e1, after.reason)
    assert after.score > before.score or e0["ok"]    # it moved only to explain the frame better
