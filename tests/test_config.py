"""Config loading: every bad field is named with what is allowed."""

from __future__ import annotations

import tomllib
from dataclasses import dataclass, field

import pytest

from deepgait_warp.config import bounds, dump_toml, from_dict, to_dict
from deepgait_warp.errors import UserInputError
from deepgait_warp.io_utils import atomic_path, atomic_write_text


@dataclass
class Inner:
    riser_m: float = field(default=0.15, metadata=bounds(0.01, 0.5))


@dataclass
class Outer:
    cells: int = field(default=20, metadata=bounds(1, 200))
    mode: str = field(default="a", metadata=bounds(choices=("a", "b")))
    size_m: tuple[float, float] = (1.0, 2.0)
    flag: bool = False
    inner: Inner = field(default_factory=Inner)


def test_defaults_and_round_trip():
    cfg = from_dict(Outer, {"cells": 3, "inner": {"riser_m": 0.2}})
    assert cfg.cells == 3 and cfg.inner.riser_m == 0.2
    back = from_dict(Outer, tomllib.loads(dump_toml(to_dict(cfg))))
    assert back == cfg


@pytest.mark.parametrize(
    "data, message",
    [
        ({"cels": 3}, "unknown key 'cels'"),
        ({"cells": 2.5}, "cfg.cells: expected an integer"),
        ({"cells": "3"}, "cfg.cells: expected an integer"),
        ({"cells": True}, "cfg.cells: expected an integer"),
        ({"cells": 0}, "cfg.cells: 0 is out of range; expected a value in [1, 200]"),
        ({"mode": "c"}, "cfg.mode: 'c' is not allowed; expected one of 'a', 'b'"),
        ({"inner": {"riser_m": -1.0}}, "cfg.inner.riser_m: -1.0 is out of range"),
        ({"inner": {"tread": 1}}, "cfg.inner: unknown key 'tread'"),
        ({"size_m": [1.0]}, "cfg.size_m: expected 2 values"),
        ({"flag": 1}, "cfg.flag: expected true or false"),
        ({"inner": 3}, "cfg.inner: expected a table"),
    ],
)
def test_bad_fields_are_named(data, message):
    with pytest.raises(UserInputError) as info:
        from_dict(Outer, data, where="cfg")
    assert message in str(info.value)


def test_atomic_write_leaves_nothing_on_failure(tmp_path):
    target = tmp_path / "out.txt"
    with pytest.raises(RuntimeError):
        with atomic_path(target) as tmp:
            tmp.write_text("half")
            raise RuntimeError("boom")
    assert list(tmp_path.iterdir()) == []
    atomic_write_text(target, "whole")
    assert target.read_text() == "whole" and len(list(tmp_path.iterdir())) == 1
