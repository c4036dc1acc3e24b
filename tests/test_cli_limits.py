"""Work that is too big is refused or announced before it starts (issue 9, section 3).

Requests past a size option's documented bound get one line naming the option, the value
and the allowed range (exit 2) at once; requests within the bounds whose memory estimate
exceeds the available memory are refused with the numbers; long jobs say what they will do
first. The oversized requests run in a subprocess with a timeout, because before these
limits they hung or died with a MemoryError traceback.
"""

from __future__ import annotations

import os
import subprocess
import sys
import time

import pytest
from _cli import run_cli

from tunedimpact import budget
from tunedimpact.studies.study import MAX_BLOCKS, SpecError, parse_spec


def run_sub(args: list[str], timeout: float = 90, env: dict | None = None):
    return subprocess.run([sys.executable, "-m", "tunedimpact", *args], capture_output=True,
                          text=True, timeout=timeout, env={**os.environ, **(env or {})})


def one_error_line(stderr: str) -> str:
    lines = [ln for ln in stderr.splitlines() if ln.strip()]
    assert len(lines) == 1, stderr
    assert lines[0].startswith("error: "), stderr
    return lines[0]


# -- the measured cases of the issue -------------------------------------------------------
@pytest.mark.parametrize(
    ("args", "option", "allowed"),
    [
        (["bifurcation", "--sigma-min", "0.3", "--sigma-max", "0.4", "--points", "100000000"],
         "--points", f"[1, {budget.MAX_BIFURCATION_POINTS}]"),
        (["orbits", "--points", "1000000000"], "--points", f"[2, {budget.MAX_ORBIT_POINTS}]"),
        (["bifurcation", "--sigma-min", "0.3", "--sigma-max", "0.4", "--record", "1000000000"],
         "--record", f"[3, {budget.MAX_RECORD_IMPACTS}]"),
        (["simulate", "--impacts", "100000000000", "--dense-dt", "1e-9"],
         "--impacts", f"[1, {budget.MAX_SIMULATION_IMPACTS}]"),
        (["bifurcation", "--sigma-min", "0.3", "--sigma-max", "0.4", "--transient",
          "1000000000"], "--transient", f"[0, {budget.MAX_TRANSIENT_IMPACTS}]"),
        (["simulate", "--transient", "1000000000000"], "--transient",
         f"[0, {budget.MAX_TRANSIENT_IMPACTS}]"),
        (["orbits", "--period", "100001"], "--period", f"[1, {budget.MAX_ORBIT_PERIOD}]"),
        (["orbits", "--rows", "100000000"], "--rows", f"[1, {budget.MAX_TABLE_ROWS}]"),
    ],
)
def test_oversized_option_is_refused_at_once(args, option, allowed):
    t0 = time.perf_counter()
    proc = run_sub(args, timeout=60)
    assert proc.returncode == 2, proc.stderr[-2000:]
    line = one_error_line(proc.stderr)
    assert option in line and allowed in line, line
    value = args[args.index(option) + 1]
    assert value in line
    assert "Traceback" not in proc.stderr
    assert time.perf_counter() - t0 < 30  # refused before any work (start-up included)


def test_dense_samples_are_counted_before_the_run():
    # 10,000 impacts at σ = 0.33 last τ ≈ 3e4: a 1e-9 Δτ would be 3e13 samples.
    t0 = time.perf_counter()
    code, _out, err = run_cli(["simulate", "--impacts", "10000", "--dense-dt", "1e-9"])
    assert code == 2
    line = one_error_line(err)
    assert "--dense-dt" in line and "50,000,000" in line and "samples" in line
    assert time.perf_counter() - t0 < 5
    code, _out, err = run_cli(["simulate", "--impacts", "10", "--t-end", "1e6",
                               "--dense-dt", "1e-3"])
    assert code == 2 and "--t-end = 1e+06" in one_error_line(err)


# -- memory ---------------------------------------------------------------------------------
def test_within_bounds_but_beyond_memory_is_refused_with_the_numbers():
    # Both sizes are within their bounds; together 2 × 1e5 σ × 1e6 points ≈ 18 TB.
    code, _out, err = run_cli(["bifurcation", "--sigma-min", "0.3", "--sigma-max", "0.4",
                               "--points", "100000", "--record", "1000000"])
    assert code == 2
    line = one_error_line(err)
    assert "estimated 18 TB" in line and "of memory is available" in line
    assert "90 B × 2 × 100000 × 1000000" in line  # how it was computed


@pytest.mark.parametrize(
    "args",
    [
        ["simulate", "--impacts", "100000"],  # 300 B × 1e5 = 30 MB
        ["orbits", "--points", "100000"],  # 2.5 kB × 1e5 = 250 MB
        ["bifurcation", "--sigma-min", "0.3", "--sigma-max", "0.4", "--points", "1000",
         "--record", "1000"],
    ],
)
def test_memory_limit_refuses_before_work(args, monkeypatch):
    monkeypatch.setenv("TUNEDIMPACT_MEMORY_LIMIT", "1000000")  # 1 MB
    t0 = time.perf_counter()
    code, out, err = run_cli(args)
    assert code == 2, err
    line = one_error_line(err)
    assert "needs an estimated" in line and "but 1 MB of memory is available" in line
    assert out == ""
    assert time.perf_counter() - t0 < 5


def test_available_memory_reads_the_machine(monkeypatch):
    monkeypatch.delenv("TUNEDIMPACT_MEMORY_LIMIT", raising=False)
    avail = budget.available_memory()
    assert avail is None or avail > 10_000_000
    monkeypatch.setenv("TUNEDIMPACT_MEMORY_LIMIT", "12345")
    assert budget.available_memory() == 12345
    for bad in ("lots", "inf", "nan", "-5", "0"):  # each one line, never a traceback
        monkeypatch.setenv("TUNEDIMPACT_MEMORY_LIMIT", bad)
        with pytest.raises(budget.BudgetError, match="TUNEDIMPACT_MEMORY_LIMIT"):
            budget.available_memory()


def test_simulate_memory_estimate_is_honest():
    """The estimate is at least the measured peak of the arrays (tracemalloc)."""
    import tracemalloc

    from tunedimpact import Parameters, simulate

    p = Parameters(restitution=0.8, force=0.005)
    simulate(p, 0.33, [0, 0.5, 0, 0], max_impacts=10)  # compiled before measuring
    n = 50_000
    tracemalloc.start()
    try:
        simulate(p, 0.33, [0, 0.5, 0, 0], max_impacts=n, chunk=20_000)
        _cur, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak <= budget.BYTES_PER_IMPACT * n <= 3 * peak


# -- plans and time estimates ---------------------------------------------------------------
def test_large_plan_is_announced_and_small_one_is_quiet():
    lines: list[str] = []
    budget.check_plan(budget.Plan("x", "10 things", 1000, "100 B × 10"), lines.append)
    assert lines == []
    budget.check_plan(budget.Plan("x", "10 things", 1000, "100 B × 10", large=True),
                      lines.append)
    assert lines == ["x: 10 things; estimated memory 1 kB (100 B × 10)"]


def test_study_says_what_it_will_do_and_how_long(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('analysis = "modes"\n[grid]\nmass_ratio = [0.01, 0.02]\n'
                    "sigma = { start = 0.1, stop = 0.5, num = 40 }\n")
    code, _out, err = run_cli(["study", str(spec), "--out", str(tmp_path / "s.zarr"),
                               "--workers", "1"])
    assert code == 0, err
    assert "study: modes at 80 points (2 × 40) in 6 blocks of 16 on 1 worker; estimated " \
           "memory" in err
    assert "first block: 16 points in" in err and "for the remaining 64 points" in err


def test_hundred_million_point_study_speaks_within_seconds(tmp_path):
    """A 1e8-point study printed nothing for 50 s; now the plan, then the time estimate."""
    spec = tmp_path / "big.toml"
    spec.write_text('analysis = "modes"\n[grid]\n'
                    "mass_ratio = { start = 0.01, stop = 0.05, num = 10000 }\n"
                    "sigma = { start = 0.1, stop = 0.5, num = 10000 }\n")
    proc = subprocess.Popen(
        [sys.executable, "-m", "tunedimpact", "study", str(spec), "--out",
         str(tmp_path / "big.zarr"), "--workers", "1"],
        stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    seen: list[str] = []
    t0 = time.perf_counter()
    try:
        for line in proc.stderr:
            seen.append(line)
            if line.startswith("first block:"):
                break
    finally:
        proc.terminate()
        proc.wait(timeout=30)
    elapsed = time.perf_counter() - t0
    text = "".join(seen)
    assert "study: modes at 100,000,000 points (10000 × 10000) in 100,000 blocks of 1000" \
        in text, text
    assert "estimated memory 6.6 GB" in text
    assert "first block: 1000 points in" in text, text
    assert elapsed < 45, (elapsed, text)


# -- study specs ----------------------------------------------------------------------------
def test_too_many_blocks_is_refused_with_the_way_out():
    # 2e6 points cut along a last axis of 2: a million blocks whatever the block size.
    data = {"analysis": "modes",
            "grid": {"mass_ratio": {"start": 0.01, "stop": 0.05, "num": 1_000_000},
                     "sigma": [0.1, 0.2]}}
    with pytest.raises(SpecError) as err:
        parse_spec(data)
    assert err.value.field == "execution.block"
    assert f"at most {MAX_BLOCKS} blocks" in str(err.value)
    assert "put the longest axis last" in str(err.value)
    # The same points with the long axis last: the automatic block grows to fit.
    data["grid"] = {"sigma": [0.1, 0.2],
                    "mass_ratio": {"start": 0.01, "stop": 0.05, "num": 1_000_000}}
    spec = parse_spec(data)
    assert spec.block == 20 and 2 * 1_000_000 // spec.block <= MAX_BLOCKS


@pytest.mark.parametrize(
    ("analysis", "option", "value", "sweep"),
    [
        ("bifurcation", "record_impacts", budget.MAX_RECORD_IMPACTS + 1, {"sigma": [0.3]}),
        ("bifurcation", "transient_impacts", budget.MAX_TRANSIENT_IMPACTS + 1,
         {"sigma": [0.3]}),
        ("peak_response", "record_periods", budget.MAX_PERIODS + 1,
         {"sigma": [0.3], "force": [0.01]}),
        ("peak_response", "transient_periods", budget.MAX_PERIODS + 1,
         {"sigma": [0.3], "force": [0.01]}),
    ],
)
def test_study_options_have_upper_bounds(analysis, option, value, sweep):
    data = {"analysis": analysis, "grid": {"restitution": [0.8]}, "sweep": sweep,
            "options": {option: value}}
    with pytest.raises(SpecError) as err:
        parse_spec(data)
    assert err.value.field == f"options.{option}"
    assert str(value) in str(err.value)


def test_study_memory_refusal(tmp_path, monkeypatch):
    spec = tmp_path / "s.toml"
    spec.write_text('analysis = "bifurcation"\n[grid]\nrestitution = [0.8, 0.7]\n'
                    "[sweep]\nsigma = { start = 0.3, stop = 0.4, num = 1000 }\n"
                    "[options]\nrecord_impacts = 1000\n")
    monkeypatch.setenv("TUNEDIMPACT_MEMORY_LIMIT", "10000000")  # 10 MB
    code, _out, err = run_cli(["study", str(spec), "--out", str(tmp_path / "b.zarr"),
                               "--workers", "1"])
    assert code == 2
    line = one_error_line(err)
    # x alone is 2 sweeps × 1000 σ × 1000 points × 8 B = 16 MB per grid point.
    assert "study: bifurcation at 2 points" in line and "but 10 MB of memory" in line
    assert not (tmp_path / "b.zarr").exists()


def test_workers_have_an_upper_bound(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('analysis = "modes"\n[grid]\nmass_ratio = [0.01]\nsigma = [0.1]\n')
    code, _out, err = run_cli(["study", str(spec), "--out", str(tmp_path / "w.zarr"),
                               "--workers", "1000000"])
    assert code == 2
    most = budget.MAX_WORKERS_PER_CORE * (os.cpu_count() or 1)
    assert f"--workers = 1000000 is out of range: must be in [0, {most}]" in one_error_line(err)


# -- documented bounds ----------------------------------------------------------------------
@pytest.mark.parametrize(
    ("command", "numbers"),
    [
        ("bifurcation", [budget.MAX_BIFURCATION_POINTS, budget.MAX_TRANSIENT_IMPACTS,
                         budget.MAX_RECORD_IMPACTS]),
        ("orbits", [budget.MAX_ORBIT_POINTS, budget.MAX_ORBIT_PERIOD, budget.MAX_TABLE_ROWS]),
        ("simulate", [budget.MAX_SIMULATION_IMPACTS, budget.MAX_TRANSIENT_IMPACTS,
                      budget.MAX_DENSE_SAMPLES]),
        ("study", [budget.MAX_WORKERS_PER_CORE]),
    ],
)
def test_bounds_are_in_the_help(command, numbers):
    from typer.testing import CliRunner

    from tunedimpact.cli import app

    result = CliRunner().invoke(app, [command, "--help"], env={"COLUMNS": "300"})
    assert result.exit_code == 0
    flat = " ".join(result.output.split())
    for n in numbers:
        assert str(n) in flat, (command, n)


def test_bounds_are_in_the_user_guide():
    from pathlib import Path

    guide = Path(__file__).resolve().parents[1] / "docs" / "user-guide.md"
    if not guide.exists():
        pytest.skip("no docs folder (installed package)")
    text = guide.read_text().replace(",", "").replace("_", "")
    for n in (budget.MAX_BIFURCATION_POINTS, budget.MAX_ORBIT_POINTS, budget.MAX_ORBIT_PERIOD,
              budget.MAX_SIMULATION_IMPACTS, budget.MAX_TRANSIENT_IMPACTS,
              budget.MAX_RECORD_IMPACTS, budget.MAX_DENSE_SAMPLES, budget.MAX_PERIODS,
              MAX_BLOCKS):
        assert str(n) in text, n
