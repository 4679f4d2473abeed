"""argparse value types shared by every command, with messages that say what is allowed."""

from __future__ import annotations

import argparse


def int_at_least(low: int):
    """An argparse ``type=`` accepting integers >= ``low`` (argparse names the option in the message)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer; expected an integer >= {low}") from None
        if value < low:
            raise argparse.ArgumentTypeError(f"{value} is out of range; expected an integer >= {low}")
        return value

    return parse


def int_in_range(low: int, high: int):
    """An argparse ``type=`` accepting integers ``low`` to ``high``."""

    def parse(text: str) -> int:
        value = int_at_least(low)(text)
        if value > high:
            raise argparse.ArgumentTypeError(f"{value} is out of range; expected an integer {low} to {high}")
        return value

    return parse


def float_in_range(low: float, high: float):
    """An argparse ``type=`` accepting finite numbers ``low`` to ``high``."""

    def parse(text: str) -> float:
        try:
            value = float(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not a number; expected a number {low} to {high}") from None
        if not low <= value <= high:
            raise argparse.ArgumentTypeError(f"{value} is out of range; expected a number {low} to {high}")
        return value

    return parse


def add_init_from_argument(parser, kind: str, example: str) -> None:
    """The ``--init-from CHECKPOINT`` option of ``deepgait train <kind>`` (handled by
    ``learning.init_from.resume_or_init_from``)."""
    parser.add_argument("--init-from", default=None, metavar="CHECKPOINT",
                        help=f"start a new run from another {kind} run's checkpoint ({example}); its "
                             "iterations count towards --iterations")
