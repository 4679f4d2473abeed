"""Output helpers shared by the commands."""

from __future__ import annotations

import contextlib
import sys


def quiet_stdout(json_mode: bool):
    """With --json, send library chatter (Warp's start-up and module-load lines) to stderr, so
    that stdout holds only the JSON document; otherwise change nothing."""
    if not json_mode:
        return contextlib.nullcontext()
    try:
        import warp as wp

        wp.config.quiet = True
    except ImportError:
        pass
    return contextlib.redirect_stdout(sys.stderr)
