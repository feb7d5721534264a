"""The poor-fit limits of reart_data.track follow the depth sensor's noise (docs/track.md: the
rule): a right fit of a model rendered at a known pose, its depth with a Kinect-class noise
sigma(z) = 0.8 mm + 1.2 mm z^2, is good near and far; fixed limits (the 1.2 m values everywhere)
call the far one poor; a fit 3 cm off is poor at every distance."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
BOX = ROOT / "assets/models/box/box_01/model.urdf"


def _noisy_frame(fitter, T, q, seed: int):
    """The model alone in front of a wall 0.5 m behind it, depth with the sensor noise."""
    from reart_data.camera import Intrinsics
    from reart_data.frame import RGBDFrame

    K = Intrinsics(580.0, 580.0, 319.5, 239.5, 640, 480)
    out = fitter.render(K, T, q)
    z = np.where(np.isfinite(out.depth), out.depth, T[2, 3] + 0.5).astype(float)
    sigma = 0.0008 + 0.0012 * z * z
    z = z + np.random.default_rng(seed).normal(0.0, 1.0, z.shape) * sigma
    return RGBDFrame(np.zeros((480, 640, 3), np.uint8), z.astype(np.float32), K, f"noisy-{T[2, 3]:.1f}m")


@pytest.mark.parametrize("distance", [0.8, 2.6])
def test_limits_follow_the_depth_noise(distance):
    from reart_data.model import ArticulatedModel
    from reart_data.track import FitSettings, ModelFitter
    from reart_data.transforms import axis_angle, make_T

    model = ArticulatedModel.from_urdf(BOX)
    T = make_T(axis_angle([1, 0, 0], 2.3) @ axis_angle([0, 0, 1], 0.4), [0.05, 0.0, distance])
    q = {"lid_hinge": 0.5}
    fitter = ModelFitter(model)
    frame = _noisy_frame(fitter, T, q, seed=3)
    right = fitter.quality(frame, T, q)
    off = fitter.quality(frame, make_T(t=[0.03, 0.0, 0.0]) @ T, q)
    fixed = ModelFitter(model, settings=FitSettings(noise_m=0.0, noise_per_m2=0.0)).quality(frame, T, q)
    sigma = 0.8 + 1.2 * distance ** 2
    print(f"\nTRACK quality at {distance} m (sigma {sigma:.1f} mm): right residual {right.residual_mm:.2f} mm, "
          f"inliers {right.inlier_share:.3f}, poor {right.poor}; fixed limits: poor {fixed.poor} ({fixed.reason}); "
          f"3 cm off: inliers {off.inlier_share:.3f}, poor {off.poor}")
    assert abs(right.depth_sigma_mm - sigma) < 0.3 * sigma     # the noise at the model's median depth
    assert not right.poor, right.reason
    assert off.poor
    assert fixed.poor == (distance > 2.0)      # the 1.2 m limits hold near, refuse a right fit far away
