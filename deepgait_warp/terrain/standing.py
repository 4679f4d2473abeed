"""Standing-pose sampler: where can the robot be put down on a terrain?

Rules (batched in numpy; a raster pre-check, then exactly against the boxes):
  * the four nominal footholds at the sampled yaw -- base-frame (+-0.44, +-0.25) m, legs
    LF, RF, LH, RH -- each tested as a disc of radius ``FOOT_DISC_RADIUS_M`` (centre plus
    ``FOOT_DISC_POINTS`` points on its rim);
  * no disc point over a gap or pit (ground must be above ``floor_z_m``) or off the raster;
  * each disc flat: max - min height inside one disc <= ``FOOT_FLATNESS_M``;
  * the four feet within ``FEET_SPREAD_M`` of each other in height;
  * the ground under the base centre no higher than the highest foot + ``BELLY_CLEARANCE_M``
    (no block under the belly); a gap under the base is allowed (straddling);
  * the base inside the terrain bounds shrunk by ``BOUNDS_MARGIN_M``.
The returned z is the mean ground height of the four footholds (on flat ground: the ground
under the base); the caller adds its stance height.
"""

from __future__ import annotations

import numpy as np

from deepgait_warp.robot.anymal_b import ANYMAL_B, LEG_NAMES, LEG_SIGNS

FOOT_DISC_RADIUS_M = 0.05
FOOT_DISC_POINTS = 8
FOOT_FLATNESS_M = 1e-3
FEET_SPREAD_M = 0.25
BELLY_CLEARANCE_M = 0.05
BOUNDS_MARGIN_M = 0.6
_GROUND_EPS_M = 1e-4
_MAX_ROUNDS = 60


def nominal_feet_xy_m() -> np.ndarray:
    """(4, 2) nominal foothold positions in the base frame, LF, RF, LH, RH."""
    f = ANYMAL_B
    x = f.base_to_haa_m[0] + f.haa_to_hfe_m[0] + f.hfe_to_kfe_m[0] + f.kfe_to_adapter_m[0]  # 0.4405
    y = f.base_to_haa_m[1] + f.haa_to_hfe_m[1] + f.hfe_to_kfe_m[1] + f.kfe_to_adapter_m[1]  # 0.246
    x, y = round(x, 2), round(y, 2)  # (0.44, 0.25): the nominal stance the project uses
    return np.array([[LEG_SIGNS[leg][0] * x, LEG_SIGNS[leg][1] * y] for leg in LEG_NAMES])


def _disc_offsets_m() -> np.ndarray:
    ang = np.arange(FOOT_DISC_POINTS) * (2 * np.pi / FOOT_DISC_POINTS)
    rim = FOOT_DISC_RADIUS_M * np.stack([np.cos(ang), np.sin(ang)], axis=1)
    return np.concatenate([np.zeros((1, 2)), rim], axis=0)  # (P, 2)


def box_ground_heights(boxes: np.ndarray, xy: np.ndarray, floor_z_m: float, chunk: int = 1024) -> np.ndarray:
    """Exact ground height (M,) at points xy (M, 2): top of the highest box covering it.

    Points are sorted by x and processed in chunks; each chunk is tested only against the
    boxes overlapping its bounding rectangle, which keeps 400-cell terrains cheap.
    """
    from deepgait_warp.terrain.boxes import box_bounds

    lo, hi = box_bounds(boxes)
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    out = np.full(len(xy), floor_z_m, dtype=np.float64)
    order = np.argsort(xy[:, 0], kind="stable")
    for s in range(0, len(xy), chunk):
        idx = order[s:s + chunk]
        p = xy[idx]
        near = ((lo[:, 0] <= p[:, 0].max()) & (hi[:, 0] >= p[:, 0].min()) &
                (lo[:, 1] <= p[:, 1].max()) & (hi[:, 1] >= p[:, 1].min()))
        blo, bhi = lo[near], hi[near]
        if len(blo) == 0:
            continue
        cover = ((p[:, None, 0] >= blo[:, 0]) & (p[:, None, 0] <= bhi[:, 0]) &
                 (p[:, None, 1] >= blo[:, 1]) & (p[:, None, 1] <= bhi[:, 1]))
        top = np.where(cover, bhi[:, 2], -np.inf).max(axis=1)
        out[idx] = np.maximum(top, floor_z_m)
    return out


def _foot_points(xy: np.ndarray, yaw: np.ndarray) -> np.ndarray:
    """(M, 4, P, 2) world xy of every disc point of every foot."""
    c, s = np.cos(yaw), np.sin(yaw)
    local = nominal_feet_xy_m()[:, None, :] + _disc_offsets_m()[None, :, :]  # (4, P, 2)
    wx = xy[:, None, None, 0] + c[:, None, None] * local[..., 0] - s[:, None, None] * local[..., 1]
    wy = xy[:, None, None, 1] + s[:, None, None] * local[..., 0] + c[:, None, None] * local[..., 1]
    return np.stack([wx, wy], axis=-1)


def _rules(h: np.ndarray, base_h: np.ndarray, floor_z_m: float) -> np.ndarray:
    """The standing rules on disc-point heights h (M, 4, P) and base-centre heights (M,)."""
    ground = (h > floor_z_m + _GROUND_EPS_M).all(axis=(1, 2))
    flat = (h.max(axis=2) - h.min(axis=2) <= FOOT_FLATNESS_M).all(axis=1)
    foot_z = h[:, :, 0]
    spread_ok = foot_z.max(axis=1) - foot_z.min(axis=1) <= FEET_SPREAD_M
    belly_ok = base_h <= foot_z.max(axis=1) + BELLY_CLEARANCE_M
    return ground & flat & spread_ok & belly_ok


def check_standing(terrain, xy: np.ndarray, yaw_rad: np.ndarray, resolution_m: float = 0.04
                   ) -> tuple[np.ndarray, np.ndarray]:
    """Validity mask (M,) and ground z (M,) for base positions xy (M, 2) and yaws (M,).

    Three stages, cheapest first: foot centres on the raster, all disc points on the raster
    (cheap, but up to half a cell off at edges), then the survivors exactly against the
    boxes, so a disc point is never accepted over a gap because a nearby raster cell
    centre had ground. (The raster stages may reject a few valid poses near edges; they
    never accept an invalid one.)
    """
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    yaw = np.asarray(yaw_rad, dtype=np.float64).reshape(-1)
    raster = terrain.raster(resolution_m)
    valid = np.zeros(len(xy), dtype=bool)
    z = np.zeros(len(xy))
    # Stage 0: the four foot centres only (1/9 of the lookups) -- rejects most pit draws.
    centres = _foot_points(xy, yaw)[:, :, 0, :]
    hc = raster.height_at(centres.reshape(-1, 2)).reshape(-1, 4)
    cand = np.flatnonzero((hc > terrain.floor_z_m + _GROUND_EPS_M).all(axis=1) &
                          (hc.max(axis=1) - hc.min(axis=1) <= FEET_SPREAD_M))
    if len(cand) == 0:
        return valid, z
    v1, z1 = _check_disc_points(terrain, raster, xy[cand], yaw[cand])
    valid[cand], z[cand] = v1, z1
    return valid, z


def _check_disc_points(terrain, raster, xy: np.ndarray, yaw: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    pts = _foot_points(xy, yaw)
    flat_pts = pts.reshape(-1, 2)
    _, _, inside = raster.indices(flat_pts)
    inside = inside.reshape(len(xy), -1).all(axis=1)
    h = raster.height_at(flat_pts).reshape(pts.shape[:3])
    valid = inside & _rules(h, raster.height_at(xy), terrain.floor_z_m)
    z = np.zeros(len(xy))
    keep = np.flatnonzero(valid)
    if len(keep):
        he = box_ground_heights(terrain.boxes, pts[keep].reshape(-1, 2), terrain.floor_z_m).reshape(-1, *pts.shape[1:3])
        be = box_ground_heights(terrain.boxes, xy[keep], terrain.floor_z_m)
        valid[keep] = _rules(he, be, terrain.floor_z_m)
        z[keep] = he[:, :, 0].mean(axis=1)
    return valid, z


def _region_rects(terrain, region: str | None) -> np.ndarray:
    from deepgait_warp.errors import UserInputError

    if region is None:
        xmin, ymin, xmax, ymax = terrain.bounds_xy
        return np.array([[xmin, ymin, xmax, ymax]], dtype=np.float64)
    if region not in terrain.regions:
        raise UserInputError(f"region: unknown region {region!r} on terrain {terrain.name!r}; "
                             f"expected one of {', '.join(sorted(terrain.regions))}")
    rects = np.asarray(terrain.regions[region], dtype=np.float64).reshape(-1, 4)
    if len(rects) == 0:
        raise UserInputError(f"region: region {region!r} on terrain {terrain.name!r} is empty")
    return rects


def sample_standing_poses(terrain, rng: np.random.Generator, n: int, region: str | None = None,
                          resolution_m: float = 0.04) -> tuple[np.ndarray, np.ndarray]:
    """n valid standing poses: positions (n, 3) = (x, y, ground z) and yaws (n,) in rad.

    Batched rejection sampling: each round draws a batch sized from the acceptance rate
    seen so far. Raises RuntimeError if the terrain (or region) has (almost) no valid pose.
    """
    n = int(n)
    if n <= 0:
        return np.zeros((0, 3)), np.zeros(0)
    rects = _region_rects(terrain, region)
    bx0, by0, bx1, by1 = terrain.bounds_xy
    m = BOUNDS_MARGIN_M
    # Clip the sampling rectangles to the margin-shrunk bounds; drop empty ones.
    rects = np.stack([np.maximum(rects[:, 0], bx0 + m), np.maximum(rects[:, 1], by0 + m),
                      np.minimum(rects[:, 2], bx1 - m), np.minimum(rects[:, 3], by1 - m)], axis=1)
    area = np.clip(rects[:, 2] - rects[:, 0], 0, None) * np.clip(rects[:, 3] - rects[:, 1], 0, None)
    if area.sum() <= 0:
        raise RuntimeError(f"no room to stand in {region or 'the terrain'} of {terrain.name!r}")
    weights = area / area.sum()
    pos_out, yaw_out = [], []
    got, drawn, accepted = 0, 0, 0
    for _ in range(_MAX_ROUNDS):
        rate = max(accepted / drawn, 1e-3) if drawn else 0.25
        batch = int(min(max((n - got) / rate * 1.3, 256), 200_000))
        which = rng.choice(len(rects), size=batch, p=weights)
        r = rects[which]
        xy = r[:, :2] + rng.random((batch, 2)) * (r[:, 2:] - r[:, :2])
        yaw = rng.uniform(-np.pi, np.pi, size=batch)
        valid, z = check_standing(terrain, xy, yaw, resolution_m)
        drawn += batch
        accepted += int(valid.sum())
        take = np.flatnonzero(valid)[: n - got]
        pos_out.append(np.concatenate([xy[take], z[take, None]], axis=1))
        yaw_out.append(yaw[take])
        got += len(take)
        if got >= n:
            return np.concatenate(pos_out), np.concatenate(yaw_out)
    raise RuntimeError(f"found only {got} of {n} standing poses in {region or 'the terrain'} of "
                       f"{terrain.name!r} after {drawn} draws")
