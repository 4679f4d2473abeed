"""Named column blocks of flat per-robot rows (observations, packed robot states)."""

from __future__ import annotations


def column_slices(layout: tuple[tuple[str, int], ...]) -> dict[str, slice]:
    """``(name, width)`` pairs in order -> name: the slice of the row it occupies."""
    out, start = {}, 0
    for name, width in layout:
        out[name] = slice(start, start + width)
        start += width
    return out
