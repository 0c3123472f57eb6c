"""Sweep and benchmark input checked before anything runs: every seed of the range (within
int64), bounded run counts (the message names the limit and why), every option of an
experiment usable in ``--grid`` (also those in an argument group), an unreachable
``--address`` refused in bounded time, a ``--controller`` module that fails to import
(any exception, or ``sys.exit``) one line. None of these start Ray."""

from __future__ import annotations

import sys
import time

import pytest

from iorac_mj import bench, runtime
from iorac_mj.bench import pool, sweep
from iorac_mj.bench.tasks import load_factory
from iorac_mj.errors import UserError
from iorac_mj.studies.base import study_parser


def _exit_code(main, argv) -> int:
    try:
        return main(argv)
    except SystemExit as exc:  # argparse
        return int(exc.code)


@pytest.mark.parametrize(
    "seeds, grid, message",
    [
        ("9223372036854775807-9223372036854775808", [], "a seed is at most 2**63 - 1"),
        ("0-100000000", [], "a sweep has at most 100000 runs"),
        ("0-999", ["--grid", "c1=" + ",".join(str(i) for i in range(1, 102))], "101000 runs"),
    ],
)
def test_sweep_ranges_are_bounded_before_anything_runs(seeds, grid, message, tmp_path, capsys):
    out = tmp_path / "s"
    start = time.monotonic()
    argv = ["arm4d_link4", "--seeds", seeds, *grid, "--out", str(out)]
    assert _exit_code(sweep.main, argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and message in err, err
    assert not out.exists() and time.monotonic() - start < 30


def test_every_seed_of_a_range_is_within_the_seed_option():
    seeds = sweep.parse_seeds(f"{runtime.MAX_SEED - 1}-{runtime.MAX_SEED}")
    assert [runtime.seed_value(str(s)) for s in seeds] == [runtime.MAX_SEED - 1, runtime.MAX_SEED]


def test_bench_seed_count_is_bounded(tmp_path, capsys):
    out = tmp_path / "b"
    assert _exit_code(bench.main, ["--seeds", "100000000", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "at most 100000 seeds" in err, err
    assert not out.exists()


@pytest.mark.parametrize("experiment", ["tawe_no_wki", "tawe_wki"])
def test_options_of_an_argument_group_are_grid_options(experiment):
    parser = study_parser(sweep.study_for(experiment))
    values = "misalignment=5,0,0,0,0,0;0,0,0,0,0,0"  # values holding commas: ';' between them
    grid = sweep.parse_grid(["strap=rigid,compliant", values], parser, experiment)
    assert [g.name for g in grid] == ["strap", "misalignment"]
    # and each value reaches the run's arguments as the experiment parses them
    assert grid[1].values == ("5,0,0,0,0,0", "0,0,0,0,0,0")
    run = sweep.plan_runs(range(1), grid, [])[2]
    args = parser.parse_args([*run.argv, "--out", "x"])
    assert (args.strap, args.misalignment) == ("compliant", "5,0,0,0,0,0")
    sweep.validate(
        experiment, sweep.plan_runs(range(1), grid, ["--duration", "0.2"])
    )  # configure accepts each
    one = sweep.parse_grid(["misalignment=5,0,0,0,0,0;"], parser, experiment)
    assert one[0].values == ("5,0,0,0,0,0",)


def test_an_unreachable_address_fails_fast(tmp_path, capsys):
    out = tmp_path / "s"
    start = time.monotonic()
    argv = ["arm4d_link4", "--seeds", "0", "--address", "127.0.0.1:1", "--out", str(out)]
    assert _exit_code(sweep.main, argv) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "--address 127.0.0.1:1: cannot reach the Ray cluster" in err, err
    assert time.monotonic() - start < 10 and not out.exists()
    with pytest.raises(UserError, match="expected HOST:PORT"):
        pool.check_address("no-port-here")


def test_a_silent_address_is_given_up_after_the_timeout():
    # a TEST-NET-1 address (RFC 5737): never answers (or the network says it is unreachable)
    start = time.monotonic()
    with pytest.raises(UserError, match="--address 192.0.2.1:6379"):
        pool.check_address("192.0.2.1:6379", timeout_s=0.5)
    assert time.monotonic() - start < 5


@pytest.mark.parametrize(
    "source, message",
    [
        ("def make(task:\n", "importing {m} failed: SyntaxError"),
        (
            "raise RuntimeError('no licence server')\n",
            "importing {m} failed: RuntimeError: no licence server",
        ),
        ("import sys\nsys.exit(0)\n", "importing {m} called sys.exit(0)"),
    ],
    ids=["syntax-error", "raises", "sys-exit"],
)
def test_a_controller_module_that_fails_to_import_is_one_line(source, message, tmp_path, monkeypatch, capsys):
    name = f"broken_controller_{abs(hash(source)) % 10**8}"
    (tmp_path / f"{name}.py").write_text(source)
    monkeypatch.syspath_prepend(str(tmp_path))
    with pytest.raises(UserError, match=message.format(m=name).replace("(", r"\(").replace(")", r"\)")):
        load_factory(f"{name}:make")
    sys.modules.pop(name, None)
    out = tmp_path / "b"
    assert _exit_code(bench.main, ["--controller", f"{name}:make", "--out", str(out)]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith("bench: error: --controller"), err
    assert not out.exists()


def test_a_sweep_whose_cluster_does_not_start_leaves_no_folder(tmp_path, monkeypatch, capsys):
    def no_cluster(workers=None, address=None):
        raise UserError("sweeps and benchmarks run on Ray: pip install 'iorac-mj[sweep]'")

    monkeypatch.setattr(pool, "cluster", no_cluster)
    out = tmp_path / "s"
    argv = ["arm4d_link4", "--seeds", "0", "--out", str(out), "--", "--duration", "0.2"]
    assert _exit_code(sweep.main, argv) == 2
    assert "run on Ray" in capsys.readouterr().err
    assert not out.exists()
