"""``--json`` on every subcommand that prints results, and ``tunedimpact --version``.

Every document has the common keys (command, schema, version, status, files) and the
command's own, documented ones (docs/user-guide.md, "JSON output"); stdout holds only the
JSON document.
"""

from __future__ import annotations

import contextlib
import io
import json
import subprocess
import sys
from importlib.metadata import version
from pathlib import Path

import pytest

from tunedimpact.cli import main

COMMON = {"command", "schema", "version", "status", "files"}


def run_json(args: list[str]) -> dict:
    out, err = io.StringIO(), io.StringIO()
    code = 0
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        try:
            main([*args, "--json"])
        except SystemExit as exc:
            code = 0 if exc.code is None else exc.code
    assert code == 0, err.getvalue()[-2000:]
    doc = json.loads(out.getvalue())  # stdout is exactly one JSON document
    assert COMMON <= set(doc)
    assert doc["command"] == args[0]
    assert doc["schema"] == 1 and doc["status"] == "ok"
    assert doc["version"] == version("tunedimpact")
    for f in doc["files"]:
        assert Path(f).exists(), f
    return doc


def test_simulate_json(tmp_path):
    out = tmp_path / "run.nc"
    doc = run_json(["simulate", "--impacts", "300", "--sigma", "0.33", "--out", str(out)])
    assert doc["files"] == [str(out)]
    assert doc["run_status"] == "MAX_IMPACTS" and doc["impacts"] == 300
    assert doc["sigma"] == 0.33 and doc["parameters"]["restitution"] == 0.8
    assert doc["t_final"] > doc["t0"] == 0.0
    assert doc["max_abs_x_at_impact"] > 0 and doc["dense_samples"] == 0
    assert {"message", "transient_impacts", "sticking_intervals",
            "max_abs_ydot_before_impact"} <= set(doc)


def test_simulate_json_with_plot(tmp_path):
    png = tmp_path / "p.png"
    doc = run_json(["simulate", "--impacts", "50", "--plot", "time", "--png", str(png)])
    assert doc["files"] == [str(png)] and doc["dense_samples"] > 0


def test_bifurcation_json(tmp_path):
    doc = run_json(["bifurcation", "--sigma-min", "0.33", "--sigma-max", "0.34", "--points", "2",
                    "--transient", "30", "--record", "6", "--direction", "both"])
    assert doc["files"] == [] and doc["sigma"] == [0.33, 0.34]
    assert set(doc["sweeps"]) == {"up", "down"}
    for sweep in doc["sweeps"].values():
        assert set(sweep) == {"n_points", "x_spread", "peak_x", "lyapunov", "chatter",
                              "sticking"}
        assert all(len(v) == 2 for v in sweep.values())
    assert doc["speeds"] == 4 and doc["impacts"] >= 4 * 36 - 8


def test_study_json(tmp_path):
    spec = tmp_path / "s.toml"
    spec.write_text('analysis = "modes"\n[grid]\nmass_ratio = [0.01, 0.02]\n'
                    "sigma = [0.1, 0.2, 0.3]\n")
    store = tmp_path / "s.zarr"
    doc = run_json(["study", str(spec), "--out", str(store), "--workers", "1"])
    assert doc["files"] == [str(store)] and doc["store"] == str(store)
    assert doc["dims"] == ["mass_ratio", "sigma"] and doc["shape"] == [2, 3]
    assert doc["points"] == 6 == doc["points_ok"]
    assert doc["points_failed"] == 0 == doc["points_not_computed"]


def test_figure_json(tmp_path):
    doc = run_json(["figure", "2", "--quick", "--out", str(tmp_path / "figs")])
    assert doc["figure"] == "2" and doc["quick"] is True
    assert {Path(f).suffix for f in doc["files"]} >= {".png", ".nc"}


def test_reproduce_json_lists_what_was_written(tmp_path, monkeypatch):
    # The full reproduction takes minutes; the CLI layer is checked with the function
    # replaced by one that writes two files as the real one does.
    import tunedimpact.reproduce as rep

    def fake(out, quick=False, progress=None):
        out = Path(out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "fig2.png").write_bytes(b"png")
        (out / "report.md").write_text("report")
        return {"figures": [out / "fig2.png"], "report": [out / "report.md"]}

    monkeypatch.setattr(rep, "reproduce", fake)
    doc = run_json(["reproduce", "--quick", "--out", str(tmp_path / "r")])
    assert doc["figures"] == [str(tmp_path / "r" / "fig2.png")]
    assert doc["report"] == [str(tmp_path / "r" / "report.md")]
    assert doc["files"] == doc["figures"] + doc["report"] and doc["quick"] is True


@pytest.mark.parametrize("args", [["linear"], ["orbits", "--points", "50"]])
def test_existing_json_commands_have_the_common_keys(args):
    doc = run_json(args)
    assert "parameters" in doc


def test_version_flag():
    proc = subprocess.run([sys.executable, "-m", "tunedimpact", "--version"],
                          capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.strip() == f"tunedimpact {version('tunedimpact')}"
