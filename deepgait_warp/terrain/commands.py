"""``deepgait terrain ...``: list the scenarios, generate mesh + preview + resolved config."""

from __future__ import annotations

from pathlib import Path

from deepgait_warp.config import dump_toml
from deepgait_warp.errors import UserInputError
from deepgait_warp.cli_types import int_at_least
from deepgait_warp.io_utils import atomic_write_bytes, atomic_write_text

DEFAULT_OUT_DIR = "out/terrain"


_seed = int_at_least(0)


def register(subparsers) -> None:
    group = subparsers.add_parser("terrain", help="terrain scenarios: list, generate")
    sub = group.add_subparsers(dest="terrain_command", required=True, parser_class=type(group))
    p_list = sub.add_parser("list", help="name the scenarios in terrains/")
    p_list.set_defaults(func=cmd_list)
    p_gen = sub.add_parser("generate", help="write NAME.obj, NAME.png (preview) and NAME.toml (resolved config)")
    p_gen.add_argument("scenario", help="a scenario name (see 'deepgait terrain list') or a path to a .toml file")
    p_gen.add_argument("--seed", type=_seed, default=None, help="override the scenario's seed")
    p_gen.add_argument("--out", default=DEFAULT_OUT_DIR, help=f"output folder (default {DEFAULT_OUT_DIR})")
    p_gen.set_defaults(func=cmd_generate)


def cmd_list(args) -> int:
    from deepgait_warp.terrain.scenario import list_scenarios

    scenarios = list_scenarios()
    width = max((len(n) for n in scenarios), default=0)
    for name, description in scenarios.items():
        print(f"{name:<{width}}  {description}")
    return 0


def cmd_generate(args) -> int:
    from deepgait_warp.terrain.preview import render_preview_png
    from deepgait_warp.terrain.scenario import build_terrain, load_scenario

    scenario = load_scenario(args.scenario, seed=args.seed)
    out_dir = Path(args.out)
    if out_dir.exists() and not out_dir.is_dir():
        raise UserInputError(f"--out: {out_dir} is not a folder; expected a folder path")
    source = Path(args.scenario)
    if source.is_file() and (out_dir / f"{scenario.name}.toml").resolve() == source.resolve():
        raise UserInputError(f"--out: {out_dir} would overwrite the input {source}; expected another folder")
    # Everything is produced in memory first: a failure up to here writes nothing.
    terrain = build_terrain(scenario)
    obj_text = terrain.mesh.export(file_type="obj", include_normals=False, include_texture=False)
    png_bytes = render_preview_png(terrain)
    toml_text = dump_toml(scenario.to_dict())
    name = scenario.name
    planned = [(out_dir / f"{name}.obj", obj_text), (out_dir / f"{name}.png", png_bytes),
               (out_dir / f"{name}.toml", toml_text)]
    written: list[Path] = []
    try:
        for path, data in planned:
            if isinstance(data, bytes):
                atomic_write_bytes(path, data)
            else:
                atomic_write_text(path, data)
            written.append(path)
    except OSError as exc:
        for path in written:  # all or nothing
            path.unlink(missing_ok=True)
        raise UserInputError(f"--out: cannot write to {out_dir} ({exc.strerror or exc}); "
                             f"expected a writable folder") from None
    print(f"wrote {', '.join(str(p) for p, _ in planned)} ({len(terrain.boxes)} boxes)")
    return 0
