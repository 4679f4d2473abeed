"""``deepgait terrain list|generate`` through deepgait_warp.cli.main."""

import tomllib

import pytest

from deepgait_warp import cli
from deepgait_warp.terrain import load_terrain, scenario_names


def test_list(capsys):
    assert cli.main(["terrain", "list"]) == 0
    lines = capsys.readouterr().out.strip().splitlines()
    names = [line.split()[0] for line in lines]
    assert names == list(scenario_names()) and len(names) >= 3  # the registry, every scenario listed
    assert all(len(line.split()) > 3 for line in lines)  # each has a description


def test_generate_writes_obj_png_toml(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli.main(["terrain", "generate", "temple_ascent", "--seed", "4", "--out", str(out)]) == 0
    assert sorted(p.name for p in out.iterdir()) == ["temple_ascent.obj", "temple_ascent.png", "temple_ascent.toml"]
    assert (out / "temple_ascent.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    resolved = tomllib.loads((out / "temple_ascent.toml").read_text())
    assert resolved["kind"] == "temple_ascent" and resolved["seed"] == 4
    assert resolved["params"]["stairs_up"]["riser_m"] == 0.12  # defaults written out in full
    # The resolved file rebuilds the same terrain.
    again = load_terrain(str(out / "temple_ascent.toml"))
    assert again.boxes.tobytes() == load_terrain("temple_ascent", seed=4).boxes.tobytes()
    text = (out / "temple_ascent.obj").read_text()
    assert text.count("\nv ") + text.startswith("v ") == 8 * len(again.boxes)


def _write(tmp_path, text, name="bad.toml"):
    p = tmp_path / name
    p.write_text(text)
    return str(p)


BAD = {
    "unknown_name": (lambda d: ["no_such_terrain"], "unknown scenario"),
    "missing_file": (lambda d: [str(d / "missing.toml")], "cannot read"),
    "not_toml": (lambda d: [_write(d, "kind = = 3")], "not valid TOML"),
    "negative_size": (lambda d: [_write(d, 'kind = "flat_world"\n[params]\nsize_x_m = -5.0\n')], "size_x_m"),
    "non_integer_cells": (lambda d: [_write(d, 'kind = "random_stairs"\n[params]\ncells_per_side = 2.5\n')],
                          "cells_per_side: expected an integer"),
    "out_of_range": (lambda d: [_write(d, 'kind = "temple_ascent"\n[params.stairs_up]\nriser_m = 0.9\n')],
                     "riser_m: 0.9 is out of range"),
    "unknown_param": (lambda d: [_write(d, 'kind = "random_stairs"\n[params]\nwobble = 1\n')], "unknown key 'wobble'"),
    "unknown_top_key": (lambda d: [_write(d, 'kind = "random_stairs"\ncolour = 1\n')], "unknown key 'colour'"),
    "unknown_kind": (lambda d: [_write(d, 'kind = "lava"\n')], "kind"),
    "bad_file_seed": (lambda d: [_write(d, 'kind = "flat_world"\nseed = -3\n')], "seed"),
    "negative_seed": (lambda d: ["flat_world", "--seed", "-1"], "--seed"),
    "text_seed": (lambda d: ["flat_world", "--seed", "abc"], "--seed"),
    "cross_field": (lambda d: [_write(d, 'kind = "temple_ascent"\n[params.stairs_down]\ncount = 12\n')],
                    "stairs_down"),
}


@pytest.mark.parametrize("case", sorted(BAD))
def test_bad_input_exits_2_with_one_line_and_no_files(case, tmp_path, capsys):
    make_args, expect = BAD[case]
    out = tmp_path / "out"
    rc = cli.main(["terrain", "generate", *make_args(tmp_path), "--out", str(out)])
    captured = capsys.readouterr()
    assert rc == 2
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("deepgait: error: "), captured.err
    assert expect in lines[0], lines[0]
    assert not out.exists() or not any(out.iterdir())


def test_write_failure_leaves_no_files(tmp_path, capsys, monkeypatch):
    import deepgait_warp.terrain.commands as commands

    def failing_write(path, data):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(commands, "atomic_write_bytes", failing_write)  # the PNG fails after the OBJ
    out = tmp_path / "out"
    out.mkdir()
    (out / "keep.txt").write_text("unrelated")
    assert cli.main(["terrain", "generate", "flat_world", "--out", str(out)]) == 2
    assert [p.name for p in out.iterdir()] == ["keep.txt"]
    assert "--out" in capsys.readouterr().err


def test_refuses_to_overwrite_the_input_file(tmp_path, capsys):
    src = tmp_path / "mine.toml"
    src.write_text('# my notes\nkind = "flat_world"\n')
    assert cli.main(["terrain", "generate", str(src), "--out", str(tmp_path)]) == 2
    assert src.read_text().startswith("# my notes") and sorted(p.name for p in tmp_path.iterdir()) == ["mine.toml"]
    assert "overwrite" in capsys.readouterr().err
