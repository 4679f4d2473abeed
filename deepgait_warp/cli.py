"""The ``deepgait`` command.

Each command group lives beside the code it drives, in a module listed in
COMMAND_MODULES. A module may define any of these hooks:

    register(subparsers)          its own top-level groups ("terrain", "sim", "export", ...)
    register_train(subparsers)    sub-commands of the shared "train" group ("train planner")
    register_eval(subparsers)     sub-commands of the shared "eval" group
    register_plot(subparsers)     sub-commands of the shared "plot" group
    register_bench(subparsers)    sub-commands of the shared "bench" group

The shared groups exist once here, so that the planner and the controller can both add
"train X" without clashing. Every sub-command sets ``func(args) -> int``.

A ``UserInputError`` (bad name, file, parameter) prints one line and exits 2; anything
else is a bug and keeps its traceback.
"""

from __future__ import annotations

import argparse
import importlib
import os
import platform
import sys

from deepgait_warp.errors import UserInputError

# Modules that contribute commands through the hooks described above.
COMMAND_MODULES = [
    "deepgait_warp.terrain.commands",
    "deepgait_warp.sim.commands",
    "deepgait_warp.feasibility.commands",
    "deepgait_warp.learning.commands",
    "deepgait_warp.planner.commands",
    "deepgait_warp.controller.commands",
    "deepgait_warp.controller.record",
    "deepgait_warp.deployment.commands",
    "deepgait_warp.demo",
]


SHARED_GROUPS = {
    "train": "train a policy (planner or controller) into a run folder",
    "eval": "evaluate a policy",
    "plot": "draw pictures of plans and runs",
    "bench": "benchmarks: rates against a baseline measured in the same run",
}


class _Parser(argparse.ArgumentParser):
    """argparse that reports usage errors as the one-line 'deepgait: error:' message."""

    def error(self, message: str):  # noqa: D401 - argparse API
        raise UserInputError(f"{self.prog}: {message}")


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="deepgait", description=__doc__.splitlines()[0])
    groups = parser.add_subparsers(dest="group", required=True, parser_class=_Parser)
    shared = {}
    for group, help_text in SHARED_GROUPS.items():
        group_parser = groups.add_parser(group, help=help_text)
        shared[group] = group_parser.add_subparsers(dest=f"{group}_target", required=True, parser_class=_Parser)
    for name in COMMAND_MODULES:
        module = importlib.import_module(name)
        if hasattr(module, "register"):
            module.register(groups)
        for group, subparsers in shared.items():
            hook = getattr(module, f"register_{group}", None)
            if hook is not None:
                hook(subparsers)
    return parser


def main(argv: list[str] | None = None) -> int:
    if platform.system() == "Linux":
        # Offscreen rendering (`deepgait run --record`) needs no display with EGL; MuJoCo reads this
        # when it is first imported, which building the parser does. A user's own setting wins.
        os.environ.setdefault("MUJOCO_GL", "egl")
    try:
        args = build_parser().parse_args(argv)
        return int(args.func(args) or 0)
    except UserInputError as exc:
        print(f"deepgait: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("deepgait: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":
    sys.exit(main())
