"""A Warp kernel launch recorded once and replayed, re-packing only the arguments that changed.

``wp.launch`` checks and packs every argument on every call; for the controller's kernels with
their ~25 arguments that costs more than the kernels' own work at 64 robots (docs/benchmarks.md).
A recorded command (``record_cmd=True``) replays with the packed arguments; ``RecordedLaunch``
re-packs an argument only when the caller passes a different object for it (a new Warp array,
another scalar), so persistent buffers with cached Warp views cost nothing per call.
"""

from __future__ import annotations

from typing import Any, Sequence

import warp as wp


class RecordedLaunch:
    def __init__(self, kernel, dim: int, device):
        self.kernel, self.dim, self.device = kernel, dim, device
        self._cmd = None
        self._args: list[Any] = []

    def __call__(self, args: Sequence[Any]) -> None:
        if self._cmd is None:
            self._cmd = wp.launch(self.kernel, dim=self.dim, inputs=list(args), device=self.device, record_cmd=True)
            self._args = list(args)
        else:
            for i, value in enumerate(args):
                if value is not self._args[i]:
                    self._cmd.set_param_at_index(i, value)
                    self._args[i] = value
        self._cmd.launch()


def run_captured(graphs: dict, key, run, device, use_graph: bool) -> None:
    """Run ``run()`` on ``device``; with ``use_graph``, as a Warp graph captured for ``key`` once.

    The first call for a ``key`` runs ``run()`` eagerly (compiling and warming up every kernel it
    launches), then captures it into ``graphs[key]`` without running it again, so that call is
    complete; later calls replay the graph without Python. Used by the Warp physics backends for
    the physics steps of one control step (on CUDA and on Warp's CPU device).
    """
    with wp.ScopedDevice(device):
        if not use_graph:
            run()
            return
        graph = graphs.get(key)
        if graph is None:
            run()
            with wp.ScopedCapture() as capture:
                run()
            graphs[key] = capture.graph
        else:
            wp.capture_launch(graph)

