"""The leg-reach model: fitted from the sampled workspace, and the LP's box inside it."""

from __future__ import annotations

import torch

from deepgait_warp.robot import reach
from deepgait_warp.robot.anymal_b import ANYMAL_B
from deepgait_warp.robot.kinematics import inverse_kinematics, nominal_stance_height_m


def test_radius_is_the_fit_of_the_sampled_workspace():
    fitted = reach.fit_leg_workspace()
    assert reach.DEFAULT_REACH.radius_m <= fitted < reach.DEFAULT_REACH.radius_m + 1e-3


def test_the_ball_describes_the_samples():
    """Horizontal extent of the samples at each height matches the ball's cross-section."""
    feet = reach.sample_leg_workspace(reach.WorkspaceSampling(samples=100_000))
    rel = feet - reach.workspace_centres_base_m()
    radius = reach.DEFAULT_REACH.radius_m
    for height in (0.35, 0.45, 0.50):
        band = (rel[..., 2] + height).abs() < 0.005
        widest = float(rel[..., :2][band].norm(dim=-1).max())
        assert abs(widest - (radius ** 2 - height ** 2) ** 0.5) < 0.02, height


def _box_grid(points_per_axis: int = 7) -> tuple[torch.Tensor, torch.Tensor]:
    """(4, P, 3) CoM − foot offsets on a grid over each foot's box (corners included)."""
    lo, hi = reach.DEFAULT_REACH.com_box_rel_foot()
    s = torch.linspace(0.0, 1.0, points_per_axis, dtype=torch.float64)
    g = torch.stack(torch.meshgrid(s, s, s, indexing="ij"), -1).reshape(-1, 3)
    return lo[:, None] + g[None] * (hi - lo)[:, None], g


def test_the_box_is_inside_the_ball_up_to_the_nominal_height():
    """Every CoM the box admits at or below the nominal stance height is reachable by that leg
    (in the ball, and by IK with the knee bent); above it the corners may leave the ball."""
    offsets, _ = _box_grid()
    feet = -offsets  # foot relative to the CoM (= base origin), level base
    dist = (feet - reach.workspace_centres_base_m()[:, None]).norm(dim=-1)
    low = offsets[..., 2] <= nominal_stance_height_m() + 1e-9
    assert low.any() and (~low).any()
    assert (dist[low] <= reach.DEFAULT_REACH.radius_m + 1e-9).all()
    assert float(dist[~low].max()) <= reach.DEFAULT_REACH.radius_m + 0.06  # the documented overshoot
    centre = feet[low.all(0)[None].expand_as(low)].reshape(4, -1, 3).clone()
    centre[..., 2] += ANYMAL_B.foot_radius_m
    q, ok = inverse_kinematics(centre.permute(1, 0, 2))
    assert ok.all()
    assert float(q.reshape(-1, 4, 3)[..., 2].abs().min()) >= reach.WorkspaceSampling().knee_bend_range_rad[0] - 0.05


def test_default_stance_is_well_inside_the_box_and_the_ball():
    lo, hi = reach.DEFAULT_REACH.com_box_rel_foot()
    rel = -reach.default_stance_feet_base_m()  # CoM − foot of the default stance
    margin = torch.minimum(rel - lo, hi - rel)
    assert float(margin[:, :2].min()) >= 0.05  # room to shift the CoM sideways and along
    assert float(margin[:, 2].min()) >= 0.01  # and to stand a little taller
    level = torch.eye(3, dtype=torch.float64)[None]
    assert reach.feet_within_reach(level, torch.zeros(1, 3, dtype=torch.float64),
                                   reach.default_stance_feet_base_m()[None], torch.ones(1, 4, dtype=torch.bool)).all()


def test_box_is_centred_over_the_workspace_and_mirrors_across_legs():
    lo, hi = reach.DEFAULT_REACH.com_box_rel_foot()
    centre = (lo + hi) / 2
    assert torch.allclose(centre[:, :2], -reach.workspace_centres_base_m()[:, :2])
    lf = centre[0]
    for leg, (sx, sy) in enumerate(((1, 1), (1, -1), (-1, 1), (-1, -1))):
        assert torch.allclose(centre[leg, :2], lf[:2] * torch.tensor([sx, sy], dtype=torch.float64))
    assert torch.allclose(hi - lo, (hi - lo)[0].expand(4, 3))
