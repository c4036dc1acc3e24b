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
    first = sorted(p.name for p in out.iterdir())
    main(["reproduce", "--out", str(out), "--quick"])
    assert sorted(p.name for p in out.iterdir()) == first  # idempotent: no leftovers


def test_every_statement_has_a_computed_value():
    rows = paper_statements(quick=True)
    assert len(rows) >= 6
    for r in rows:
        assert r.ours is not None and r.ours != ""
        if isinstance(r.ours, float):
            assert math.isfinite(r.ours)
        assert r.note
