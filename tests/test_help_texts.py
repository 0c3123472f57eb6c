"""``--help`` of every command: whole sentences (a description is not %-formatted by
argparse, so no ``%%``; the WAM description is its docstring's whole first paragraph);
``simulate()`` draws no progress bar when stderr is not a terminal unless asked."""

from __future__ import annotations

import pytest
from _twolink import AdaptivePD, TwoLinkPlant, sine_reference, write_model

from iorac_mj import bench
from iorac_mj.bench import sweep
from iorac_mj.replay import main as replay_main
from iorac_mj.sim import simulate
from iorac_mj.studies.base import study_main


def _help(main, capsys) -> str:
    with pytest.raises(SystemExit) as info:
        main(["--help"])
    assert info.value.code == 0
    return capsys.readouterr().out


@pytest.mark.parametrize("experiment", sweep.EXPERIMENTS)
def test_experiment_help_is_whole_sentences(experiment, capsys):
    text = _help(study_main(sweep.study_for(experiment)), capsys)
    description = text.split("\n\n")[1]
    assert "%%" not in text
    assert description.rstrip().endswith((".", ")")), description


@pytest.mark.parametrize("main", [sweep.main, bench.main, replay_main], ids=["sweep", "bench", "replay"])
def test_tool_help_has_no_doubled_percent(main, capsys):
    text = _help(main, capsys)
    assert "%%" not in text


def test_sweep_help_says_95_percent(capsys):
    assert "95 % confidence interval" in " ".join(_help(sweep.main, capsys).split())


def test_simulate_draws_no_bar_off_a_terminal_unless_asked(tmp_path, capsys):
    plant = TwoLinkPlant(write_model(tmp_path))
    simulate(plant, AdaptivePD(), sine_reference(0.2))  # capsys: stderr is not a terminal
    assert capsys.readouterr().err == ""
    simulate(plant, AdaptivePD(), sine_reference(0.2), progress=True)
    assert "step" in capsys.readouterr().err
