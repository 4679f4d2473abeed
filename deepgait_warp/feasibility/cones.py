"""Contact wrench cones as generators (V-representation), no cone conversion.

Each point contact gets ``num_generators`` friction-cone edges (an inscribed,
conservative pyramid, tips on the true cone)::

    g_j = normalize(n + μ sinθ_j t1 + μ cosθ_j t2),  θ_j = π/4 + 2πj/N_g

The contact normal n is world z: a support phase carries foot positions, not terrain
normals. The tangents t1, t2 are the heading (yaw) frame axes of the phase's base, so that
rotating a whole case about z rotates its cones with it (yaw invariance is exact).

A foot at p contributes the wrench generators [g_j; p × g_j] (force; moment about the
origin). The centroidal wrench w lies in the cone iff w = G·λ for some λ ≥ 0. We keep λ as
LP variables (see docs/feasibility.md for why). Inactive feet keep their columns with
λ fixed to 0 by the box bounds, so that every case of a batch has the same shape.

Two-contact margin: with two point contacts the cone is flat (5-D): the moment about the
line through the feet must vanish exactly, so verdicts are fragile. We relax it by a
documented moment slack: two extra generators ±[0; ε·e] (e the unit support-line
direction, ε = ``slack`` in the scaled units) with weights bounded to [0, 1], placed in
the (otherwise unused) generator slots of an inactive foot.
"""

from __future__ import annotations

import math

import torch


def friction_generators(mu: torch.Tensor, yaw: torch.Tensor, num_generators: int) -> torch.Tensor:
    """(N,G,3) unit friction-cone edges in the world frame, normal +z, tangents along the heading."""
    j = torch.arange(num_generators, dtype=mu.dtype, device=mu.device)
    theta = math.pi / 4 + 2 * math.pi * j / num_generators
    # local (heading-frame) edge: (μ sinθ, μ cosθ, 1)
    lx = mu[:, None] * torch.sin(theta)[None]
    ly = mu[:, None] * torch.cos(theta)[None]
    cy, sy = torch.cos(yaw)[:, None], torch.sin(yaw)[:, None]
    g = torch.stack([cy * lx - sy * ly, sy * lx + cy * ly, torch.ones_like(lx)], -1)
    return g / g.norm(dim=-1, keepdim=True)


def wrench_generators(feet: torch.Tensor, contacts: torch.Tensor, mu: torch.Tensor, yaw: torch.Tensor,
                      num_generators: int, moment_scale_m: float, two_contact_slack: float):
    """Wrench-cone generators of one stance per case.

    feet (N,F,3) relative to the problem origin, contacts (N,F) bool (F feet slots, usually 4). Moments are divided by
    ``moment_scale_m`` (a length) so that force and moment rows have the same magnitude.
    Returns G (N,6,F·N_g) and the per-column upper bound (N,F·N_g): 0 for unused columns,
    +inf for friction edges, 1 for the two-contact slack columns.
    """
    n, nf = feet.shape[0], feet.shape[1]
    g = friction_generators(mu, yaw, num_generators)  # (N,Ng,3)
    force = g[:, None].expand(n, nf, num_generators, 3)
    moment = torch.cross(feet[:, :, None, :].expand_as(force), force, dim=-1) / moment_scale_m
    gens = torch.cat([force, moment], -1)  # (N,F,Ng,6)
    active = contacts[:, :, None].expand(n, nf, num_generators)
    gens = gens * active[..., None]
    upper = torch.where(active, torch.full_like(gens[..., 0], math.inf), torch.zeros_like(gens[..., 0]))

    if two_contact_slack > 0 and num_generators >= 2:
        two = contacts.sum(-1) == 2
        if bool(two.any()):
            idx = torch.nonzero(two).squeeze(-1)
            c = contacts[idx]
            order = torch.argsort((~c).to(torch.int8), dim=-1, stable=True)  # stance feet first
            p_a = feet[idx, order[:, 0]]
            p_b = feet[idx, order[:, 1]]
            free_foot = order[:, 2]  # an inactive foot: its slots hold the slack columns
            e = p_b - p_a
            e = e / e.norm(dim=-1, keepdim=True).clamp_min(1e-9)
            slack = torch.zeros(idx.shape[0], 2, 6, dtype=feet.dtype, device=feet.device)
            slack[:, 0, 3:] = two_contact_slack * e
            slack[:, 1, 3:] = -two_contact_slack * e
            gens[idx, free_foot, 0:2] = slack
            upper[idx, free_foot, 0:2] = 1.0
    return gens.reshape(n, nf * num_generators, 6).transpose(1, 2), upper.reshape(n, nf * num_generators)
