"""Preview PNG: top-down elevation (colour bar, named regions outlined and labelled) and
an oblique 3-D view of the boxes. Rendered with matplotlib's Agg backend into bytes, so
the caller decides where (and whether) the file is written."""

from __future__ import annotations

import io

import numpy as np

# Region outline colours; regions not listed cycle through the fallback ones.
_REGION_COLOURS = {"stairs": "#e6194b", "gaps": "#f032e6", "stepping_stones": "#f58231",
                   "bridge": "#00b4c8", "flat": "#808080", "start": "#3cb44b", "goal": "#c8a000"}
_FALLBACK = ["tab:pink", "tab:olive", "tab:brown", "tab:gray"]
_TILE_M = 0.5  # 3-D view: faces are split into tiles of at most this size
_MAX_PREVIEW_CELLS = 600  # per side; keeps the image small and the render fast


def render_preview_png(terrain, dpi: int = 110) -> bytes:
    import matplotlib
    matplotlib.use("Agg", force=False)
    from matplotlib.backends.backend_agg import FigureCanvasAgg
    from matplotlib.figure import Figure
    from matplotlib.patches import Rectangle
    from mpl_toolkits.mplot3d.art3d import Poly3DCollection

    xmin, ymin, xmax, ymax = terrain.bounds_xy
    span = max(xmax - xmin, ymax - ymin)
    res = max(0.04, span / _MAX_PREVIEW_CELLS)
    raster = terrain.raster(0.04 if res == 0.04 else round(res, 3))
    wide = (xmax - xmin) > 2.5 * (ymax - ymin)   # long courses: stack the two views
    fig = Figure(figsize=(13, 9.5) if wide else (16, 6.8), dpi=dpi)
    FigureCanvasAgg(fig)
    grid = fig.add_gridspec(2, 1, height_ratios=[1, 1.5]) if wide else fig.add_gridspec(1, 2, wspace=0.3)
    ax = fig.add_subplot(grid[0])
    ax3 = fig.add_subplot(grid[1], projection="3d")

    heights = raster.heights
    ground = heights > terrain.floor_z_m + 1e-6
    vmin = float(heights[ground].min()) if ground.any() else terrain.floor_z_m
    vmax = float(heights.max())
    if vmax - vmin < 1e-3:
        vmax = vmin + 0.1
    shown = np.ma.masked_where(~ground, heights).T  # imshow wants [row = y, col = x]
    cmap = matplotlib.colormaps["viridis"].with_extremes(bad="black")
    extent = (raster.origin_xy[0], raster.origin_xy[0] + heights.shape[0] * raster.resolution_m,
              raster.origin_xy[1], raster.origin_xy[1] + heights.shape[1] * raster.resolution_m)
    im = ax.imshow(shown, origin="lower", extent=extent, cmap=cmap, vmin=vmin, vmax=vmax,
                   interpolation="nearest", aspect="equal")
    cb = fig.colorbar(im, ax=ax, fraction=0.03 if wide else 0.046, pad=0.02)
    cb.set_label("ground height z [m]")
    fallback = iter(_FALLBACK * 10)
    for name, rects in terrain.regions.items():
        if name == "flat" and len(terrain.regions) > 1:
            continue  # landings are obvious; outlining them too clutters the view
        colour = _REGION_COLOURS.get(name) or next(fallback)
        for k, (x0, y0, x1, y1) in enumerate(rects):
            ax.add_patch(Rectangle((x0, y0), x1 - x0, y1 - y0, fill=False, lw=1.8, ec=colour))
            if k == 0 or name == "stairs":
                ax.text(x0 + 0.05 * (x1 - x0) + 0.05, y1 + 0.04 * span / (4 if wide else 1), name,
                        color="white", fontsize=9, fontweight="bold", va="bottom",
                        bbox=dict(facecolor=colour, alpha=0.9, pad=1.5, lw=0))
    pad = 0.08 * (ymax - ymin) + 0.5
    ax.set_xlim(xmin - 0.2, xmax + 0.2)
    ax.set_ylim(ymin - 0.2, ymax + pad + (0.6 if wide else 0.0))
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title(f"{terrain.name} ({terrain.kind}, seed {terrain.seed}): top view, {len(terrain.boxes)} boxes\n"
                 f"black = no ground (pit floor at z = {terrain.floor_z_m:g} m)", fontsize=10)

    _draw_boxes_3d(ax3, terrain, cmap, vmin, vmax, Poly3DCollection)
    buf = io.BytesIO()
    fig.subplots_adjust(left=0.05, right=0.97, top=0.92, bottom=0.08)
    fig.savefig(buf, format="png")
    return buf.getvalue()


def _draw_boxes_3d(ax, terrain, cmap, vmin, vmax, Poly3DCollection) -> None:
    """Top and side faces of every box above the pit floor, coloured by height."""
    boxes = terrain.boxes
    lo, hi = boxes[:, :3] - boxes[:, 3:], boxes[:, :3] + boxes[:, 3:]
    keep = hi[:, 2] > terrain.floor_z_m + 1e-6  # skip the pit-floor slab
    lo, hi = lo[keep], hi[keep]
    base_z = max(terrain.floor_z_m, vmin - 0.3)  # do not draw the full 1 m deep walls
    faces, values, tops = [], [], []
    for (x0, y0, _), (x1, y1, z1) in zip(lo, hi):
        z0 = base_z
        # Large faces are split into tiles: matplotlib depth-sorts whole polygons, and a
        # 3 m landing drawn as one polygon would be painted over its neighbours.
        xs = np.linspace(x0, x1, int(np.ceil((x1 - x0) / _TILE_M - 1e-9)) + 1)
        ys = np.linspace(y0, y1, int(np.ceil((y1 - y0) / _TILE_M - 1e-9)) + 1)
        for a, b in zip(xs[:-1], xs[1:]):
            for c, d in zip(ys[:-1], ys[1:]):
                faces.append([(a, c, z1), (b, c, z1), (b, d, z1), (a, d, z1)])
                values.append(1.0)
            for yw, shade in ((y0, 0.75),):  # back-face culling: the camera looks from -x, -y
                faces.append([(a, yw, z0), (b, yw, z0), (b, yw, z1), (a, yw, z1)])
                values.append(shade)
        for c, d in zip(ys[:-1], ys[1:]):
            for xw in (x0,):
                faces.append([(xw, c, z0), (xw, d, z0), (xw, d, z1), (xw, c, z1)])
                values.append(0.6)
        tops += [z1] * (len(faces) - len(tops))  # walls take their tread's colour, darkened
    tops = np.array(tops)
    norm = np.clip((tops - vmin) / (vmax - vmin), 0, 1)
    colours = cmap(norm)
    colours[:, :3] *= np.array(values)[:, None]
    ax.add_collection3d(Poly3DCollection(faces, facecolors=colours, edgecolors=(0, 0, 0, 0.08), lw=0.3))
    xmin, ymin, xmax, ymax = terrain.bounds_xy
    ax.set_xlim(xmin, xmax)
    ax.set_ylim(ymin, ymax)
    zspan = max(vmax - base_z, 0.1)
    ax.set_zlim(base_z, base_z + zspan)
    # Stretch z so height changes are visible, but keep x and y to scale.
    long_side = max(xmax - xmin, ymax - ymin)
    ax.set_box_aspect((xmax - xmin, max(ymax - ymin, 0.25 * long_side), max(0.15 * long_side, zspan)),
                      zoom=1.25 if (xmax - xmin) > 2.5 * (ymax - ymin) else 0.95)
    ax.view_init(elev=32, azim=-125)
    ax.locator_params(axis="y", nbins=4)
    ax.locator_params(axis="z", nbins=4)
    ax.set_xlabel("x [m]")
    ax.set_ylabel("y [m]")
    ax.set_title("oblique view (z axis in m, heights exaggerated)")
