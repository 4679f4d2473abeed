"""Batched LP assembly: from two support phases to proxsuite matrices, no loop over cases.

Unknowns z = [x (3), λ_1, …, λ_K]: x is the free CoM control point relative to the
problem origin (the start CoM c0), λ_k ≥ 0 the generator weights of wrench point k.
``build_blocks`` gives the LP in block form (LPBlocks: per wrench point W_k, w0_k, G_k; the
geometric rows on x), which the certificate fast path works on; ``LPBlocks.dense`` lays it
out as the dense matrices proxsuite takes (LPBatch), only for the cases that need the solver.
Rows (all cases of a batch have the same sizes):

    equality    W_k x − G_k λ_k = −w0_k              6 per wrench point
    inequality  l ≤ a·c(x) ≤ u                          3 per kinematic point (box in the base frame)
                −a ≤ c̈(x) ≤ a                            3 per acceleration point (if enabled)
    box         0 ≤ λ ≤ upper,  |x| ≤ 10 m              proxsuite box constraints

Scaling: wrenches are divided by m·g (force) and m·g·L (moment, L = MOMENT_SCALE_M), so λ
is in body weights and rows are O(1).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from deepgait_warp.feasibility import bezier, cones
from deepgait_warp.feasibility.config import FeasibilityConfig
from deepgait_warp.frames import world_to_base
from deepgait_warp.phases import SupportPhase
from deepgait_warp.robot.reach import DEFAULT_REACH

GRAVITY_M_S2 = 9.81
MOMENT_SCALE_M = 0.5
X_BOUND_M = 10.0
OLD, COMMON, NEW = 0, 1, 2
# A kinematic row whose coefficient on the free point is below this does not bound it (the
# curve's ends; in continuous mode also each piece's second control point, where the free
# point's Bernstein weight has zero slope). Such a row is violated beyond _CONSTANT_ROW_TOL_M.
_ALPHA_MIN = 1e-9
_CONSTANT_ROW_TOL_M = 1e-9


@dataclass
class Transition:
    """The geometric data of N transitions, relative to the origin c0 (world axes)."""

    origin: torch.Tensor  # (N,3) world position of c0
    points: torch.Tensor  # (N,5,3) Bézier control points, free one zero
    duration_s: torch.Tensor  # (N,) T = t_S(prev) + t_E(next)
    s_switch: torch.Tensor  # (N,) t_S / T
    feet: tuple  # per stance (old, common, new): (N,4,3)
    contacts: tuple  # per stance: (N,4) bool
    yaw: tuple  # per stance: (N,)
    rotation: tuple  # per stance: (N,3,3) base rotation (world from base) of its phase
    mu: torch.Tensor  # (N,)

    def select(self, index: torch.Tensor) -> "Transition":
        """The cases picked by an index tensor."""
        pick = lambda t: t[index]  # noqa: E731
        return Transition(pick(self.origin), pick(self.points), pick(self.duration_s), pick(self.s_switch),
                          tuple(map(pick, self.feet)), tuple(map(pick, self.contacts)), tuple(map(pick, self.yaw)),
                          tuple(map(pick, self.rotation)), pick(self.mu))


def com_of(phase: SupportPhase, offset_base_m) -> torch.Tensor:
    off = torch.as_tensor(offset_base_m, dtype=phase.base_position.dtype)
    return phase.base_position + torch.matmul(phase.base_rotation, off)


def make_transition(prev: SupportPhase, nxt: SupportPhase, mu: torch.Tensor, cfg: FeasibilityConfig) -> Transition:
    c0 = com_of(prev, cfg.com_offset_base_m)
    c1 = com_of(nxt, cfg.com_offset_base_m) - c0
    duration = prev.t_switch + nxt.t_elapsed
    safe_T = duration.clamp_min(max(cfg.min_duration_s, 1e-6))
    points = bezier.control_points(torch.zeros_like(c0), prev.base_velocity, c1, nxt.base_velocity, safe_T)
    common = prev.contacts & nxt.contacts
    feet_old = prev.feet - c0[:, None]
    feet_new = nxt.feet - c0[:, None]
    return Transition(
        origin=c0, points=points, duration_s=safe_T, s_switch=(prev.t_switch / safe_T).clamp(0.0, 1.0),
        feet=(feet_old, feet_old, feet_new), contacts=(prev.contacts, common, nxt.contacts),
        yaw=(prev.yaw(), prev.yaw(), nxt.yaw()),
        rotation=(prev.base_rotation, prev.base_rotation, nxt.base_rotation), mu=mu,
    )


def stance_box(tr: Transition, stance: int):
    """(lower, upper, axes): the box lower ≤ a·c ≤ upper (N,3) of the CoM, a the rows of ``axes``
    (N,3,3), the phase's base axes in world coordinates: the box turns with the base, its roll and
    pitch included, as the legs do. The intersection over the stance feet of their CoM boxes."""
    lo_rel, hi_rel = DEFAULT_REACH.com_box_rel_foot()  # (4,3) each
    axes = tr.rotation[stance].transpose(1, 2)
    foot_h = world_to_base(tr.rotation[stance], tr.feet[stance])  # (N,4,3)
    act = tr.contacts[stance][..., None]
    inf = torch.tensor(float("inf"), dtype=foot_h.dtype)
    lower = torch.where(act, foot_h + lo_rel.to(foot_h), -inf).amax(1)
    upper = torch.where(act, foot_h + hi_rel.to(foot_h), inf).amin(1)
    return lower, upper, axes


def _cross_matrix(v: torch.Tensor) -> torch.Tensor:
    z = torch.zeros_like(v[..., 0])
    x, y, w = v.unbind(-1)
    return torch.stack([torch.stack([z, -w, y], -1), torch.stack([w, z, -x], -1), torch.stack([-y, x, z], -1)], -2)


def wrench_affine(tr: Transition, s: torch.Tensor, terms=None):
    """Scaled centroidal wrench at s (N,K) as W (N,K,6,3), w0 (N,K,6): w = W·x + w0.

    ``terms``: the curve's affine terms at s if already computed (bezier.affine_terms).
    """
    alpha, beta, alpha_dd, beta_dd = terms if terms is not None else bezier.affine_terms(tr.points, tr.duration_s, s)
    g = torch.tensor([0.0, 0.0, -GRAVITY_M_S2], dtype=beta.dtype)
    gamma = beta_dd - g  # c̈ − g without the free point's part
    eye = torch.eye(3, dtype=beta.dtype).expand(*alpha.shape, 3, 3)
    w_force = alpha_dd[..., None, None] * eye
    w_moment = alpha_dd[..., None, None] * _cross_matrix(beta) - alpha[..., None, None] * _cross_matrix(gamma)
    W = torch.cat([w_force, w_moment / MOMENT_SCALE_M], -2) / GRAVITY_M_S2
    w0 = torch.cat([gamma, torch.cross(beta, gamma, dim=-1) / MOMENT_SCALE_M], -1) / GRAVITY_M_S2
    return W, w0


def _piece_nodes(tr: Transition, degree: int):
    """s at degree+1 even nodes on each of the two pieces: (N,2,degree+1)."""
    u = torch.linspace(0.0, 1.0, degree + 1, dtype=tr.duration_s.dtype)
    a = tr.s_switch[:, None]
    return torch.stack([a * u, a + (1 - a) * u], 1)


def constraint_points(tr: Transition, cfg: FeasibilityConfig):
    """Where each constraint family is imposed, as affine terms and stance labels.

    Returns (wrench W, w0, wrench stance (K,)), (kin α, β, kin stance (Kk,)), (acc α̈, β̈) (None
    without an acceleration bound).
    Discrete: samples; continuous: Bézier control points of each piece (convex hull).
    """
    N = tr.duration_s.shape[0]
    if cfg.mode == "discrete":
        n = cfg.samples_per_phase
        u = torch.linspace(0.0, 1.0, n, dtype=tr.duration_s.dtype)
        a = tr.s_switch[:, None]
        s_old = a * u[:-1]  # excludes the switch
        s_new = a + (1 - a) * u[1:]
        s = torch.cat([s_old, a, s_new], 1)  # (N, 2n-1)
        stance = [OLD] * (n - 1) + [COMMON] + [NEW] * (n - 1)
        terms = bezier.affine_terms(tr.points, tr.duration_s, s)
        W, w0 = wrench_affine(tr, s, terms)
        alpha, beta, alpha_dd, beta_dd = terms
        # at the switch the CoM must suit both the old and the new stance boxes
        k_idx = list(range(n)) + list(range(n - 1, 2 * n - 1))
        k_stance = [OLD] * n + [NEW] * n
        kin = (alpha[:, k_idx], beta[:, k_idx], k_stance)
        acc = (alpha_dd, beta_dd)
        return (W, w0, stance), kin, acc

    # continuous: wrench is degree 6 on each piece, CoM degree 4, acceleration degree 2
    def control(values: torch.Tensor, degree: int) -> torch.Tensor:
        # values (N,2,degree+1,...) at even nodes -> control points, same shape
        M = bezier.bernstein_fit_matrix(degree, values.dtype)
        flat = values.reshape(*values.shape[:3], -1)
        return torch.matmul(M, flat).reshape(values.shape)

    s_w = _piece_nodes(tr, 6).reshape(N, -1)
    W, w0 = wrench_affine(tr, s_w)
    W = control(W.reshape(N, 2, 7, 6, 3), 6)
    w0 = control(w0.reshape(N, 2, 7, 6), 6)
    # piece 1: 0..5 old, 6 at the switch (common); piece 2: 0 is the same point, 1..6 new
    W = torch.cat([W[:, 0], W[:, 1, 1:]], 1)
    w0 = torch.cat([w0[:, 0], w0[:, 1, 1:]], 1)
    stance = [OLD] * 6 + [COMMON] + [NEW] * 6

    s_k = _piece_nodes(tr, 4).reshape(N, -1)
    alpha, beta, _, _ = bezier.affine_terms(tr.points, tr.duration_s, s_k)
    alpha = control(alpha.reshape(N, 2, 5), 4).reshape(N, -1)
    beta = control(beta.reshape(N, 2, 5, 3), 4).reshape(N, -1, 3)
    kin = (alpha, beta, [OLD] * 5 + [NEW] * 5)

    if cfg.acc_bound_m_s2 <= 0:  # no acceleration rows: their terms are not needed
        return (W, w0, stance), kin, None
    s_a = _piece_nodes(tr, 2).reshape(N, -1)
    _, _, add, bdd = bezier.affine_terms(tr.points, tr.duration_s, s_a)
    add = control(add.reshape(N, 2, 3), 2).reshape(N, -1)
    bdd = control(bdd.reshape(N, 2, 3, 3), 2).reshape(N, -1, 3)
    return (W, w0, stance), kin, (add, bdd)


@dataclass
class LPBlocks:
    """The LP of N cases in block form: what the certificate fast path needs, no dense matrices.

    Wrench point k holds  W_k x + w0_k = G_k λ_k,  0 ≤ λ_k ≤ λ_upper_k,  and the geometric rows
    lo ≤ rows·x ≤ hi,  |x| ≤ X_BOUND_M. ``dense`` lays the same LP out for proxsuite (LPBatch);
    ``residual`` is the one re-verification rule for a candidate point of either form.
    """

    W: torch.Tensor  # (N,K,6,3)
    w0: torch.Tensor  # (N,K,6)
    G: torch.Tensor  # (N,K,6,c): generators of point k's stance, zero columns past its width
    lam_upper: torch.Tensor  # (N,K,c): 0 on padding and on inactive feet
    widths: tuple  # (K,) columns of point k's block in the dense LP
    rows: torch.Tensor  # (N,R,3) kinematic and acceleration rows on x
    rows_lo: torch.Tensor  # (N,R)
    rows_hi: torch.Tensor  # (N,R)
    # The kinematic rows folded per stance (OLD, NEW): axes_s·x ∈ [kin_lo_s, kin_hi_s] (base
    # frame of the stance's phase; ±inf where no row bounds x; lo = +inf, hi = −inf where a row that
    # does not depend on x is violated).
    kin_axes: torch.Tensor  # (N,2,3,3)
    kin_lo: torch.Tensor  # (N,2,3)
    kin_hi: torch.Tensor  # (N,2,3)
    # (K,) the stance (OLD, COMMON, NEW) of each wrench point: points of one stance share G_k
    # and λ_upper_k, so the certificate's first round factorises once per stance
    point_stance: tuple = ()
    # (N,3) the chord midpoint (c0 + c1)/2 relative to c0: where the certificate's second pass
    # looks for the free point (certify.py)
    x_chord: torch.Tensor | None = None

    def __len__(self) -> int:
        return self.W.shape[0]

    def select(self, index: torch.Tensor) -> "LPBlocks":
        """The cases picked by an index tensor."""
        pick = lambda t: t[index]  # noqa: E731
        return LPBlocks(pick(self.W), pick(self.w0), pick(self.G), pick(self.lam_upper), self.widths,
                        pick(self.rows), pick(self.rows_lo), pick(self.rows_hi),
                        pick(self.kin_axes), pick(self.kin_lo), pick(self.kin_hi), self.point_stance,
                        None if self.x_chord is None else pick(self.x_chord))

    def kinematics_empty(self, tol_m: float = 1e-9) -> torch.Tensor:
        """(N,) bool: no free point x satisfies the kinematic rows alone, so the LP is INFEASIBLE.

        Each stance's rows are one box in its base frame (they are the box's axes scaled by
        α ≥ 0; a row that does not depend on x either holds or empties the box). Two bounded
        boxes are disjoint iff a separating axis exists among their 3 + 3 face normals and the
        9 cross products of their edges (the separating-axis test for oriented boxes). Exact,
        with ``tol_m`` of slack towards "not empty"; the proof is the pair of disjoint intervals.
        A box with an unbounded side is left to the LP.
        """
        lo, hi, axes = self.kin_lo, self.kin_hi, self.kin_axes  # (N,2,3), (N,2,3), (N,2,3 rows,3)
        empty = (lo > hi + tol_m).flatten(1).any(1)
        bounded = torch.isfinite(lo).flatten(1).all(1) & torch.isfinite(hi).flatten(1).all(1) & ~empty
        if bool(bounded.any()):
            zero = torch.zeros_like(lo)
            centre_box = torch.where(bounded[:, None, None], (lo + hi) / 2, zero)  # in each box's axes
            half = torch.where(bounded[:, None, None], (hi - lo).clamp_min(0) / 2, zero)
            centre = torch.matmul(centre_box.unsqueeze(-2), axes).squeeze(-2)  # world
            crosses = torch.cross(axes[:, 0, :, None, :].expand(-1, 3, 3, 3),
                                  axes[:, 1, None, :, :].expand(-1, 3, 3, 3), dim=-1).reshape(-1, 9, 3)
            normals = torch.cat([axes[:, 0], axes[:, 1], crosses], 1)  # (N,15,3)
            length = normals.norm(dim=-1)
            usable = length > 1e-9  # parallel edges give no axis of their own
            normals = normals / length.clamp_min(1e-9)[..., None]
            dots = torch.matmul(normals, axes.reshape(-1, 6, 3).transpose(1, 2)).view(-1, 15, 2, 3).abs()  # (N,15,2 boxes,3 axes)
            radius = (dots * half[:, None]).sum(-1).sum(-1)  # (N,15): both boxes' projected radii
            gap = torch.matmul(normals, (centre[:, 0] - centre[:, 1]).unsqueeze(-1)).squeeze(-1).abs()
            empty |= bounded & (usable & (gap > radius + tol_m)).any(1)
        return empty

    def residual(self, x: torch.Tensor, lam: torch.Tensor, index: torch.Tensor | None = None):
        """How far (x (M,3), λ (M,K,c)) is from satisfying the LP of the cases ``index`` (all when
        None), after clipping both to their bounds.

        Returns the larger of the equality residual and the violation of the geometric rows
        (M,), and the clipped x and λ. NaN inputs give a NaN residual.
        """
        pick = (lambda t: t) if index is None else (lambda t: t[index])  # noqa: E731
        W, w0, G, rows = pick(self.W), pick(self.w0), pick(self.G), pick(self.rows)
        xc = x.clamp(-X_BOUND_M, X_BOUND_M)
        lc = torch.minimum(lam.clamp_min(0.0), pick(self.lam_upper))
        eq = (W @ xc[:, None, :, None])[..., 0] + w0 - (G @ lc[..., None])[..., 0]
        eq_res = eq.abs().flatten(1).amax(1)
        if rows.shape[1]:
            cx = (rows @ xc[..., None])[..., 0]
            in_res = torch.maximum(pick(self.rows_lo) - cx, cx - pick(self.rows_hi)).amax(1)
        else:
            in_res = torch.zeros_like(eq_res)
        return torch.maximum(eq_res, in_res), xc, lc

    def offsets(self) -> list[int]:
        """First column of each wrench point's block in the dense LP, and the column count at the end."""
        out = [3]
        for w in self.widths:
            out.append(out[-1] + w)
        return out

    def dense(self) -> "LPBatch":
        """The same LP as dense matrices (proxsuite's input)."""
        N, K = self.W.shape[:2]
        dtype = self.W.dtype
        offsets = self.offsets()
        n = offsets[-1]
        A = torch.zeros(N, K, 6, n, dtype=dtype)
        A[..., :3] = self.W
        z_upper = torch.empty(N, n, dtype=dtype)
        z_upper[:, :3] = X_BOUND_M
        for k, w in enumerate(self.widths):
            A[:, k, :, offsets[k]:offsets[k + 1]] = -self.G[:, k, :, :w]
            z_upper[:, offsets[k]:offsets[k + 1]] = self.lam_upper[:, k, :w]
        z_lower = torch.zeros(N, n, dtype=dtype)
        z_lower[:, :3] = -X_BOUND_M
        C = torch.zeros(N, self.rows.shape[1], n, dtype=dtype)
        C[..., :3] = self.rows
        # proxsuite wants finite bounds; ±1e20 acts as "none"
        return LPBatch(A.reshape(N, 6 * K, n).contiguous(), (-self.w0).reshape(N, 6 * K).contiguous(), C,
                       self.rows_lo.clamp_min(-1e20).contiguous(), self.rows_hi.clamp_max(1e20).contiguous(),
                       z_lower, z_upper, wrench_blocks=tuple(zip(offsets[:-1], offsets[1:])), blocks=self)


@dataclass
class LPBatch:
    """Dense LP data for N cases (float64, C-contiguous torch tensors)."""

    A: torch.Tensor  # (N, n_eq, n)   equalities A z = b
    b: torch.Tensor  # (N, n_eq)
    C: torch.Tensor  # (N, n_in, n)   l <= C z <= u
    l: torch.Tensor  # (N, n_in)
    u: torch.Tensor  # (N, n_in)
    z_lower: torch.Tensor  # (N, n)  box bounds on z
    z_upper: torch.Tensor  # (N, n)
    # (first, end) columns of −G_k for wrench point k, whose equality rows are 6k … 6k+5
    wrench_blocks: tuple = ()
    # the block form it was laid out from (None for a hand-made LP)
    blocks: LPBlocks | None = None

    def select(self, index: torch.Tensor) -> "LPBatch":
        """The cases picked by an index tensor (same columns and rows)."""
        return LPBatch(*(t[index].contiguous() for t in (self.A, self.b, self.C, self.l, self.u, self.z_lower,
                                                          self.z_upper)),
                       wrench_blocks=self.wrench_blocks,
                       blocks=None if self.blocks is None else self.blocks.select(index))

    def unpack(self, z: torch.Tensor):
        """A dense point z (M, n) as (x (M,3), λ (M,K,c)) of the block form."""
        lam = torch.zeros(z.shape[0], *self.blocks.lam_upper.shape[1:], dtype=z.dtype)
        for k, (s, e) in enumerate(self.wrench_blocks):
            lam[:, k, : e - s] = z[:, s:e]
        return z[:, :3], lam

    def pack(self, x: torch.Tensor, lam: torch.Tensor) -> torch.Tensor:
        """The dense point of (x, λ) (inverse of ``unpack``)."""
        z = torch.empty(x.shape[0], self.A.shape[-1], dtype=x.dtype)
        z[:, :3] = x
        for k, (s, e) in enumerate(self.wrench_blocks):
            z[:, s:e] = lam[:, k, : e - s]
        return z


def _compact_stance(feet: torch.Tensor, contacts: torch.Tensor, keep: int):
    """Stance feet first, then the first ``keep`` feet: fewer LP columns when no case has 4 feet."""
    order = torch.argsort((~contacts).to(torch.int8), dim=-1, stable=True)[:, :keep]
    return torch.gather(feet, 1, order[..., None].expand(-1, -1, 3)), torch.gather(contacts, 1, order)


def build_blocks(tr: Transition, cfg: FeasibilityConfig) -> LPBlocks:
    """The LP of every case in block form (no loop over cases)."""
    N = tr.duration_s.shape[0]
    dtype = tr.duration_s.dtype
    (W, w0, w_stance), (k_alpha, k_beta, k_stance), acc = constraint_points(tr, cfg)
    slack = cfg.two_contact_slack_nm / (cfg.mass_kg * GRAVITY_M_S2 * MOMENT_SCALE_M)
    gens, uppers = [], []
    for st in (OLD, COMMON, NEW):
        count = tr.contacts[st].sum(-1)
        keep = int(count.max()) if N else 0
        if slack > 0 and bool((count == 2).any()):
            keep = max(keep, 3)  # the slack columns live in an inactive foot's slots
        keep = max(keep, 1)
        feet, contacts = _compact_stance(tr.feet[st], tr.contacts[st], keep)
        G, up = cones.wrench_generators(feet, contacts, tr.mu, tr.yaw[st], cfg.num_generators, MOMENT_SCALE_M, slack)
        gens.append(G)
        uppers.append(up.clamp_max(cfg.max_generator_weight))
    width = max(g.shape[-1] for g in gens)
    pad = lambda t: torch.nn.functional.pad(t, (0, width - t.shape[-1]))  # noqa: E731
    stance_index = torch.tensor(w_stance)
    G = torch.stack([pad(g) for g in gens], 1)[:, stance_index]  # (N,K,6,c)
    lam_upper = torch.stack([pad(u) for u in uppers], 1)[:, stance_index]  # (N,K,c)

    # kinematic rows: axes·(α x + β) within the stance box
    boxes = {st: stance_box(tr, st) for st in set(k_stance)}
    k_lo = torch.stack([boxes[st][0] for st in k_stance], 1)  # (N,Kk,3)
    k_hi = torch.stack([boxes[st][1] for st in k_stance], 1)
    k_axes = torch.stack([boxes[st][2] for st in k_stance], 1)  # (N,Kk,3,3)
    h_beta = torch.matmul(k_axes, k_beta.unsqueeze(-1)).squeeze(-1)
    rows = [(k_alpha[..., None, None] * k_axes).reshape(N, -1, 3)]
    lows = [(k_lo - h_beta).reshape(N, -1)]
    ups = [(k_hi - h_beta).reshape(N, -1)]
    if cfg.acc_bound_m_s2 > 0:
        a_alpha, a_beta = acc
        eye = torch.eye(3, dtype=dtype)
        rows.append((a_alpha[..., None, None] * eye).reshape(N, -1, 3))
        lows.append((-cfg.acc_bound_m_s2 - a_beta).reshape(N, -1))
        ups.append((cfg.acc_bound_m_s2 - a_beta).reshape(N, -1))
    # per stance: axes·x within the intersection over its points of (bound − axes·β)/α, α > 0
    inf = torch.tensor(float("inf"), dtype=dtype)
    stance_of = torch.tensor(k_stance)
    kin_axes, kin_lo, kin_hi = [], [], []
    for st in (OLD, NEW):
        pick = stance_of == st
        a = k_alpha[:, pick][..., None]  # (N,k,1)
        free = a > _ALPHA_MIN
        safe = torch.where(free, a, torch.ones_like(a))
        lo_rel, hi_rel = k_lo[:, pick] - h_beta[:, pick], k_hi[:, pick] - h_beta[:, pick]
        # a row that does not bound x holds or fails on its own: a failing one empties the box
        broken = (~free & ((lo_rel > _CONSTANT_ROW_TOL_M) | (hi_rel < -_CONSTANT_ROW_TOL_M))).any(1)
        kin_lo.append(torch.where(broken, inf, torch.where(free, lo_rel / safe, -inf).amax(1)))
        kin_hi.append(torch.where(broken, -inf, torch.where(free, hi_rel / safe, inf).amin(1)))
        kin_axes.append(boxes[st][2] if st in boxes else tr.rotation[st].transpose(1, 2))
    return LPBlocks(W, w0, G, lam_upper, tuple(gens[st].shape[-1] for st in w_stance),
                    torch.cat(rows, 1), torch.cat(lows, 1), torch.cat(ups, 1),
                    torch.stack(kin_axes, 1), torch.stack(kin_lo, 1), torch.stack(kin_hi, 1), tuple(w_stance),
                    (tr.points[:, 0] + tr.points[:, -1]) / 2)


def assemble(tr: Transition, cfg: FeasibilityConfig) -> LPBatch:
    """The dense LP of every case (``build_blocks(tr, cfg).dense()``)."""
    return build_blocks(tr, cfg).dense()
