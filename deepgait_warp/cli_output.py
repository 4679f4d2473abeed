"""Output helpers shared by the commands."""

from __future__ import annotations

import contextlib
import sys


def silence_warp_module_loads() -> None:
    """Warp logs one line per loaded kernel module at its INFO level: keep warnings and errors only."""
    import warp as wp

    wp.config.log_level = wp.LOG_WARNING


def quiet_stdout(json_mode: bool):
    """With --json, send library chatter (Warp's start-up and module-load lines) to stderr, so
    that stdout holds only the JSON document; otherwise change nothing."""
    if not json_mode:
        return contextlib.nullcontext()
    silence_warp_module_loads()
    return contextlib.redirect_stdout(sys.stderr)
