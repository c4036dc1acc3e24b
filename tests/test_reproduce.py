"""`tunedimpact reproduce --quick`: every figure and the report exist, every statement row has
a computed value, and re-running overwrites cleanly."""

from __future__ import annotations

import math

from tunedimpact.cli import main
from tunedimpact.figures import FIGURES
from tunedimpact.reproduce import paper_statements


def test_reproduce_quick_writes_everything(tmp_path):
    out = tmp_path / "rep"
    main(["reproduce", "--out", str(out), "--quick"])
    for n in FIGURES:
        for ext in ("png", "pdf", "nc"):
            assert (out / f"fig{n}.{ext}").stat().st_size > 0
    md = (out / "report.md").read_text()
    html = (out / "report.html").read_text()
    assert "| where |" in md and "<table>" in html
    assert "QUICK" in md.splitlines()[0] and "QUICK" in html  # a --quick report says so
    assert "| verdict |" in md and "<th>verdict</th>" in html
    first = sorted(p.name for p in out.iterdir())
    main(["reproduce", "--out", str(out), "--quick"])
    assert sorted(p.name for p in out.iterdir()) == first  # idempotent: no leftovers


def test_every_statement_has_a_computed_value():
    rows = paper_statements(quick=True)
    assert len(rows) >= 6
    keys = [r.key for r in rows]
    assert len(set(keys)) == len(keys)
    for want in ("no_resonance_edge", "resonance_3007", "sigma_res", "fcr_2993",
                 "grazing_loop_1", "grazing_loop_2", "fig11a_trend", "fig11b_trend",
                 "fig11c_trend", "tuning_from_gamma"):
        assert want in keys
    for r in rows:
        assert r.ours is not None and r.ours != ""
        if isinstance(r.ours, float):
            assert math.isfinite(r.ours)
        else:
            assert "nan" not in str(r.ours).lower().split()  # a real value, not a NaN
        assert r.note
    by = {r.key: r for r in rows}
    # numbers the paper's own equations give (computed independently in test_linear too)
    assert abs(by["no_resonance_edge"].ours - 2.9665) < 1e-4
    assert abs(by["tuning_from_gamma"].ours - (1.51 / 0.16) ** 0.5) < 1e-12
