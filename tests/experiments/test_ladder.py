"""The ladder (v2i/experiments/ladder.py): the same seeds on several radio models or readings, and the conclusions that change."""

import math

import pytest

from v2i.cli import main
from v2i.errors import ConfigError
from v2i.experiments import tables
from v2i.experiments.ladder import conclusion, flips, folder_name, ladder, parse_values, report_markdown


def _table(changes):
    """A one-row table of 'ended' with the given (change %, p) per column 0.5 and 0.8, baseline 0."""
    cells = {(1.0, 0.0): tables.Cell(n=5, mean=100.0, std=1.0, ci_low=99, ci_high=101, is_baseline=True)}
    for col, (ch, p) in zip((0.5, 0.8), changes):
        cells[(1.0, col)] = tables.Cell(
            n=5, mean=100 + ch, std=1.0, ci_low=0, ci_high=0, change_n=5, change_mean=ch, change_std=1.0, p_value=p
        )
    return tables.PairedTable(
        indicator="ended",
        rows="equipped_junctions",
        cols="penetration",
        row_values=(1.0,),
        col_values=(0.0, 0.5, 0.8),
        cells=cells,
        baseline=0.0,
        test="wilcoxon",
        n_seeds=20,
    )


def test_a_conclusion_is_the_sign_and_the_significance_of_the_paired_change():
    c = conclusion(_table([(4.2, 0.01), (-1.0, 0.3)]).cell(1.0, 0.5))
    assert (c.sign, c.significant) == (1, True) and c.text() == "+4.2 % (p=0.01) *"
    assert conclusion(_table([(4.2, 0.01), (-1.0, 0.3)]).cell(1.0, 0.0)) is None  # the baseline itself


def test_flips_are_changes_of_sign_or_of_significance():
    by = {
        "ideal": [_table([(0.2, 0.6), (3.0, 0.001)])],
        "statistical": [_table([(9.0, 0.001), (2.5, 0.002)])],
        "event": [_table([(-1.0, 0.4), (2.0, 0.01)])],
    }
    found = flips(by)
    assert [(f.col, f.what) for f in found] == [(0.5, "sign")]
    by["event"] = [_table([(1.0, 0.4), (2.0, 0.01)])]
    assert [(f.col, f.what) for f in flips(by)] == [(0.5, "significance")]
    md = report_markdown("grid", "comm", by, "t")
    assert (
        "| Ended vehicles | 100 % | 50 % | significance | +0.2 % (p=0.6) | +9.0 % (p=0.001) * | +1.0 % (p=0.4) |" in md
    )
    # the side-by-side table: one line per cell, one column per model
    assert "| 100 % | 80 % | 103.0 (+3.0 %, p=0.001) | 102.5 (+2.5 %, p=0.002) | 102.0 (+2.0 %, p=0.01) |" in md


def test_no_flip_says_so():
    same = {"a": [_table([(1.0, 0.01), (2.0, 0.01)])], "b": [_table([(3.0, 0.02), (2.0, 0.001)])]}
    assert flips(same) == []
    assert "None: every conclusion holds" in report_markdown("grid", "comm", same, "t")


def test_values_and_folders():
    assert parse_values("ideal, statistical", "--comm") == ["ideal", "statistical"]
    with pytest.raises(ConfigError, match="names 'ideal' twice"):
        parse_values("ideal,ideal", "--comm")
    assert folder_name("variant", "priority_clock=restart") == "variant-priority_clock=restart"
    with pytest.raises(ConfigError, match="ladder axis must be one of"):
        ladder("grid", "radio", "ideal")
    with pytest.raises(ConfigError, match="unknown reading"):
        ladder("junction", "variant", "default,clock=restart")


def test_ladder_over_readings_on_the_same_seeds(tmp_path):
    lad = ladder(
        "junction",
        "variant",
        "default,priority_clock=restart",
        traffic="ca",
        comm="statistical",
        seeds=1,
        quick=True,
        out=tmp_path,
        progress=False,
        executor="sequential",
    )
    assert (tmp_path / "ladder.md").read_text() == lad.markdown
    assert sorted(p.name for p in tmp_path.iterdir() if p.is_dir()) == [
        "variant-default",
        "variant-priority_clock=restart",
    ]
    rest = lad.reproductions["priority_clock=restart"]
    assert rest.experiment.base.param_dict == {"priority_clock": "restart"}
    assert lad.reproductions["default"].experiment.seeds == rest.experiment.seeds
    ai = {
        name: next(t for t in r.tables if t.indicator == "mean_action_interval")
        for name, r in lad.reproductions.items()
    }
    # same seeds: the baseline (penetration 0) is the fixed program under both readings
    assert ai["default"].cell(300.0, 0.0).mean == ai["priority_clock=restart"].cell(300.0, 0.0).mean == 45.0
    assert not math.isnan(ai["default"].cell(300.0, 1.0).change_mean)


def test_cli_ladder_refuses_two_lists(capsys):
    assert main(["reproduce", "grid", "--comm", "ideal,event", "--traffic", "ca,sumo", "--quick"]) == 2
    assert "varies one thing at a time" in capsys.readouterr().err
