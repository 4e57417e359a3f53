"""``v2i plot-run``: one traced run over time; a file that is not a run trace is a one-line error."""

from __future__ import annotations

import json

import pytest

from v2i.cli import main


@pytest.fixture(scope="module")
def trace(tmp_path_factory):
    p = tmp_path_factory.mktemp("t") / "run.jsonl"
    assert (
        main(
            [
                "run",
                "--scenario",
                "grid",
                "--duration",
                "120",
                "--penetration",
                "0.5",
                "--equipped-junctions",
                "0.5",
                "--trace",
                str(p),
                "--json",
            ]
        )
        == 0
    )
    return p


def _err(capsys):
    err = capsys.readouterr().err.strip()
    assert err.startswith("error: ") and len(err.splitlines()) == 1, err
    return err


@pytest.mark.parametrize("ext", ["png", "pdf"])
def test_writes_figure(trace, tmp_path, capsys, ext):
    capsys.readouterr()
    out = tmp_path / f"fig.{ext}"
    assert main(["plot-run", str(trace), "--out", str(out)]) == 0
    msg = capsys.readouterr().out
    assert "32 approaches of 16 junction(s)" in msg and "120 samples" in msg
    head = out.read_bytes()[:8]
    assert head.startswith(b"\x89PNG") if ext == "png" else head.startswith(b"%PDF")


def test_one_junction(trace, tmp_path, capsys):
    capsys.readouterr()
    assert main(["plot-run", str(trace), "--out", str(tmp_path / "j.png"), "--junction", "J11"]) == 0
    assert "of 1 junction(s)" in capsys.readouterr().out


def test_bad_input(trace, tmp_path, capsys):
    capsys.readouterr()
    other = tmp_path / "other.jsonl"
    other.write_text(json.dumps({"kind": "signal", "t": 0, "junction": "C", "state": {}}) + "\n")
    text = tmp_path / "notes.txt"
    text.write_text("hello\n")
    cases = [
        ([str(trace), "--out", str(tmp_path / "f.gif")], "unknown output format '.gif'"),
        ([str(tmp_path / "none.jsonl"), "--out", str(tmp_path / "f.png")], "no such file"),
        ([str(other), "--out", str(tmp_path / "f.png")], "not a v2i run trace"),
        ([str(text), "--out", str(tmp_path / "f.png")], "not JSON"),
        ([str(trace), "--out", str(tmp_path / "f.png"), "--junction", "J99"], "'J99' is not a junction"),
        ([str(trace), "--out", str(tmp_path / "no" / "f.png")], "does not exist"),
    ]
    for args, needle in cases:
        assert main(["plot-run", *args]) == 2, args
        assert needle in _err(capsys)
    assert not (tmp_path / "f.png").exists()


def test_fallback_windows_are_drawn(tmp_path, capsys):
    from v2i.viz.plot_run import plot_run

    p = tmp_path / "f.jsonl"
    args = ["run", "--duration", "120", "--param", "rsu_outage=C:20-50", "--param", "radio_blackout=100-120"]
    assert main([*args, "--trace", str(p), "--json"]) == 0
    capsys.readouterr()
    out = plot_run(p, tmp_path / "f.png")
    assert out["fallbacks"] == 2 and (tmp_path / "f.png").stat().st_size > 0
