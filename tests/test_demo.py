"""``deepgait demo``: bad input is refused before anything is written."""

from deepgait_warp.cli import main


def test_demo_bad_input(tmp_path, capsys):
    for argv in (["demo", "--episodes", "0", "--out", str(tmp_path / "d")],
                 ["demo", "--episodes", "many", "--out", str(tmp_path / "d")],
                 ["demo", "--frobnicate"]):
        assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 3 and all(line.startswith("deepgait: error:") for line in err)
    assert not (tmp_path / "d").exists()
