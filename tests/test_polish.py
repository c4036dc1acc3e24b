"""Consistency and polish (issue 9, section 6): one f_cr rule, neutral orbits at e = 1, the
designer's tuning band and ``DesignFile.sigma``, figures a reader can read alone, tables in a
narrow terminal, the report's verdicts, and the study grid checks."""

from __future__ import annotations

import dataclasses
import json
import re
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt
import numpy as np
import pytest

import tunedimpact as ti
from tunedimpact.analysis import orbits
from tunedimpact.analysis.linear import critical_force, linear_response, no_resonance_band
from tunedimpact.cli import main
from tunedimpact.reproduce import Statement, write_report
from tunedimpact.structures.parameters import Parameters
from tunedimpact.structures.units import DesignError, load_design
from tunedimpact.studies.study import SpecError, parse_spec

ROOT = Path(__file__).resolve().parents[1]
NASA = ROOT / "examples" / "nasa_rig_order3.toml"
PAPER = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)


@dataclasses.dataclass
class _Run:
    returncode: int
    stdout: str
    stderr: str


@pytest.fixture
def cli(capsys, monkeypatch):
    """Run the CLI in-process (output captured, not a terminal); ``columns`` sets COLUMNS."""

    def run(*args: str, columns: int | None = None) -> _Run:
        if columns is None:
            monkeypatch.delenv("COLUMNS", raising=False)
        else:
            monkeypatch.setenv("COLUMNS", str(columns))
        with pytest.raises(SystemExit) as info:
            main(list(args))
            raise SystemExit(0)
        out = capsys.readouterr()
        return _Run(info.value.code or 0, out.out, out.err)

    return run


# -- 1. one f_cr rule ------------------------------------------------------------------------
def test_critical_force_follows_the_parameters_damping_everywhere():
    (sr,) = ti.resonance_speeds(PAPER)
    sig = np.linspace(sr - 0.02, sr + 0.02, 41)
    damped = PAPER.replace(damping=0.01)
    _, yd = ti.complex_amplitudes(damped, sig, force=1.0)
    # default = the parameters' damping; the override gives the undamped Eq. (11) value
    np.testing.assert_allclose(critical_force(damped, sig), 1.0 / np.abs(yd), rtol=1e-12)
    np.testing.assert_allclose(critical_force(damped, sig, damped=True), 1.0 / np.abs(yd),
                               rtol=1e-12)
    np.testing.assert_allclose(critical_force(damped, sig, damped=False),
                               critical_force(PAPER, sig), rtol=1e-12)
    assert np.max(critical_force(damped, sig) / critical_force(damped, sig, damped=False)) > 5
    # response_curve and linear_response report the same number as critical_force
    rc = orbits.response_curve(damped, sig[::10], stability=False)
    np.testing.assert_allclose(rc["f_cr"].values, critical_force(damped, sig[::10]), rtol=1e-12)
    assert "damped" in rc["f_cr"].attrs["long_name"]
    lr = linear_response(damped, sig)
    np.testing.assert_allclose(lr["f_cr"].values, critical_force(damped, sig), rtol=1e-12)
    np.testing.assert_allclose(lr["f_cr_undamped"].values,
                               critical_force(damped, sig, damped=False), rtol=1e-12)
    # undamped parameters: every route gives Eq. (11)
    rc0 = orbits.response_curve(PAPER, sig[::10], stability=False)
    np.testing.assert_allclose(rc0["f_cr"].values, critical_force(PAPER, sig[::10], damped=False),
                               rtol=1e-10)


def test_linear_cli_f_cr_follows_damping(cli):
    r = cli("linear", "--json", "--speed", "0.15", "--zeta1", "0.01", "--zeta2", "0.01")
    assert r.returncode == 0, r.stderr
    row = json.loads(r.stdout)["critical_force"][0]
    damped = Parameters(damping=0.01)
    assert row["f_cr"] == pytest.approx(float(critical_force(damped, 0.15)), rel=1e-12)
    assert row["f_cr_undamped"] == pytest.approx(
        float(critical_force(damped, 0.15, damped=False)), rel=1e-12)


# -- 2. neutral orbits at e = 1 ----------------------------------------------------------------
@pytest.mark.parametrize("law", ["paper", "pivot"])
def test_e1_undamped_orbits_are_neutral_not_stable(law):
    p = PAPER.replace(restitution=1.0, impact_law=law)
    sig = np.linspace(0.05, 0.6, 300)
    ds = orbits.response_curve(p, sig)
    neutral = ds["neutral"].values == 1
    stable = ds["stable"].values == 1
    assert neutral.sum() >= 5
    # a conservative map has no asymptotically stable orbit: no verdict rests on round-off
    assert not stable.any()
    assert not (neutral & stable).any()
    dev = np.abs(ds["max_multiplier"].values - 1.0)
    tol = ds["multiplier_tol"].values
    assert np.all(dev[neutral] <= tol[neutral])
    assert np.all(tol[neutral] < 1e-8)  # tied to the computed accuracy, not a loose band
    # every orbit that is not neutral is far from the unit circle
    others = (ds["sign_ok"].values == 1) & ~neutral
    assert np.all(dev[others] > 1e3 * np.nanmax(tol[neutral]))
    k = int(np.flatnonzero(neutral.any(axis=1))[0])
    orbit = next(o for o in orbits.symmetric_orbits(p, float(sig[k]))
                 if o.branch == int(np.flatnonzero(neutral[k])[0]))
    assert orbit.neutral and not orbit.stable and orbit.stability == "neutral"


def test_neutral_sets_agree_between_impact_laws_and_vanish_with_dissipation():
    sig = np.linspace(0.05, 0.6, 300)
    a = orbits.response_curve(PAPER.replace(restitution=1.0), sig)
    b = orbits.response_curve(PAPER.replace(restitution=1.0, impact_law="pivot"), sig)
    np.testing.assert_array_equal(a["neutral"].values, b["neutral"].values)
    for p in (PAPER, PAPER.replace(restitution=1.0, damping=0.01)):
        assert not orbits.response_curve(p, sig)["neutral"].values.any()


def test_neutral_in_cli_table_and_figure(cli):
    r = cli("orbits", "--restitution", "1", "--sigma-min", "0.33", "--sigma-max", "0.345",
             "--points", "40", "--rows", "40", "--json")
    assert r.returncode == 0, r.stderr
    rows = json.loads(r.stdout)["orbits"]
    assert any(o["stability"] == "neutral" for o in rows)
    assert all(not (o["neutral"] and o["stable"]) for o in rows)
    table = cli("orbits", "--restitution", "1", "--sigma-min", "0.33", "--sigma-max", "0.345",
                 "--points", "40", "--rows", "40")
    assert "neutral" in table.stdout
    from tunedimpact.figures.orbits import plot_fig8

    ds = orbits.response_curve(PAPER.replace(restitution=1.0), np.linspace(0.1, 0.3, 200))
    for name in ("kind", "sigma", "branch"):
        ds[f"event_{name}"] = ("event", np.array([], dtype=str if name == "kind" else float))
    fig = plot_fig8(ds)
    styles = {ln.get_linestyle() for ax in fig.axes for ln in ax.get_lines()
              if ln.get_gid() == "neutral"}
    assert styles == {":"}
    plt.close(fig)


# -- 3. the designer's band and DesignFile.sigma --------------------------------------------
def test_unrealisable_band_left_out_of_the_designers_output(cli):
    full = no_resonance_band(Parameters())
    assert full[0][0] == 0.0 and full[0][1] < 0.1  # γ > 400 there
    real = no_resonance_band(Parameters(), realisable=True)
    assert real == full[1:]
    r = cli("linear", "--design", str(NASA), "--json")
    assert r.returncode == 0, r.stderr
    bands = json.loads(r.stdout)["no_resonance_band"]
    assert bands and all(hi is None or hi > 1.0 for _lo, hi in bands)
    text = cli("linear", "--design", str(NASA)).stdout
    assert "0.0000000000" not in text and "2.96659" in text


def test_design_file_sigma_is_a_number():
    rig = load_design(NASA)
    assert isinstance(rig.sigma, float) and rig.sigma == pytest.approx(0.334212, abs=1e-6)
    assert rig.sigmas == (rig.sigma,)
    two = load_design(ROOT / "examples" / "paper_dimensionless.toml")
    assert len(two.sigmas) > 1
    with pytest.raises(DesignError, match="sigmas"):
        _ = two.sigma
    assert "rig.sigma" in (ROOT / "README.md").read_text()


# -- 4. figures a reader can read alone --------------------------------------------------------
@pytest.fixture(scope="module")
def figures():
    from tunedimpact.figures import FIGURES

    out = {}
    for n in sorted(FIGURES, key=int):
        spec = FIGURES[n]
        ds = spec.compute(quick=True)
        out[n] = (ds, spec.plot(ds))
    yield out
    for _ds, fig in out.values():
        plt.close(fig)


def _titles(fig) -> str:
    parts = [fig._suptitle.get_text() if fig._suptitle is not None else ""]
    parts += [ax.get_title() for ax in fig.axes]
    return "\n".join(parts)


#: The parameters that define each figure's case, as they must appear in its title.
CASE = {
    "2": ("μ = 0.024", "δ = 0.67", "α = 0.84", "ñ = 3.007"),
    "3": ("μ = 0.024", "δ = 0.67", "α = 0.84", "ñ = 3.007"),
    "4": ("μ = 0", "δ = 0.67"),
    "5": ("μ = 0.024", "δ = 0.67", "α = 0.84", "n = 3"),
    "6": ("μ = 0.024", "δ = 0.67", "α = 0.84", "n = 3", "ñ = 2.993"),
    "7": ("μ = 0.024", "ñ = 3.007", "e = 0.5", "f = 0.01", "σ = 0.17", "ζ = 1 %"),
    "8": ("μ = 0.024", "ñ = 3.007", "e = 0.8", "f = 0.005", "undamped"),
    "9": ("μ = 0.024", "ñ = 3.007", "e = 0.8", "f = 0.005", "σ = 0.34"),
    "10": ("μ = 0.024", "ñ = 3.007", "e = 0.8", "f = 0.005", "σ = 0.343"),
    "11": ("δ = 0.67", "α = 0.84", "n = 3", "e = 0.9", "μ = 0.006", "ñ = 3.28"),
}


def test_titles_name_the_case(figures):
    for n, (_ds, fig) in figures.items():
        text = _titles(fig)
        legend_text = " ".join(t.get_text() for leg in _legends(fig) for t in leg.get_texts())
        for want in CASE[n]:
            assert want in text or want in legend_text, (n, want, text)


def _legends(fig):
    return [ax.get_legend() for ax in fig.axes if ax.get_legend() is not None] + list(
        fig.legends)


def test_axis_labels_carry_units(figures):
    unit = re.compile(r"\[[^\]]+\]")
    for n, (_ds, fig) in figures.items():
        for ax in fig.axes:
            if not ax.has_data():
                continue
            for label in (ax.get_xlabel(), ax.get_ylabel()):
                if label:  # shared axes are labelled once (bottom row, left column)
                    assert unit.search(label), (n, label)
        assert any(ax.get_ylabel() for ax in fig.axes) and any(ax.get_xlabel() for ax in fig.axes)


def test_legends_lie_outside_the_data(figures):
    for n, (_ds, fig) in figures.items():
        fig.canvas.draw()
        renderer = fig.canvas.get_renderer()
        legends = _legends(fig)
        assert legends or n == "10", n  # Fig. 10 has one unlabelled series per panel
        for leg in legends:
            box = leg.get_window_extent(renderer)
            for ax in fig.axes:
                if ax.has_data():
                    assert not box.overlaps(ax.get_window_extent(renderer)), (n, ax.get_title())


def test_fig7_and_fig9a_say_they_show_the_models_attractor(figures):
    for n in ("7", "9"):
        title = figures[n][1]._suptitle.get_text()
        assert "attractor" in title and "paper" in title and "unstable" in title
        assert "docs/theory.md" in title
    assert "(a)" in figures["9"][1]._suptitle.get_text()


def _phase_line(fig, gid):
    lines = [ln for ax in fig.axes for ln in ax.get_lines() if ln.get_gid() == gid]
    assert lines
    return lines


def test_phase_portraits_reach_the_stops_and_break_at_impacts(figures):
    ds7, fig7 = figures["7"]
    (line,) = _phase_line(fig7, "phase_y")
    _check_breaks(np.asarray(line.get_xdata(), float), np.asarray(line.get_ydata(), float))
    ds9, fig9 = figures["9"]
    lines = _phase_line(fig9, "simulated")
    y, yd = (np.asarray(v, float) for v in (lines[1].get_xdata(), lines[1].get_ydata()))
    _check_breaks(y, yd)  # Fig. 9(b): the simulated loop reaches both stops
    assert np.nanmin(y) == -1.0 and np.nanmax(y) == 1.0


def _check_breaks(y, yd):
    gaps = np.flatnonzero(np.isnan(y))
    assert gaps.size > 0
    assert np.nanmax(np.abs(y)) == 1.0
    for g in gaps:
        # on both sides of each break the state is on a stop; the velocity jumps there
        assert abs(y[g - 1]) == 1.0 and abs(y[g + 1]) == 1.0 and y[g - 1] == y[g + 1]
        assert yd[g - 1] != yd[g + 1]
    assert np.all(np.abs(y[np.isfinite(y)]) <= 1.0)


# -- 5. tables in a narrow terminal or a pipe ----------------------------------------------------
def _assert_no_broken_pairs(text: str, width: int) -> None:
    lines = text.splitlines()
    assert lines
    for a, b in zip(lines, lines[1:], strict=False):
        assert not re.search(r"=\s*$", a), (a, b)
        assert not re.match(r"\s*=", b), (a, b)
    assert max(len(s) for s in lines) <= width


def test_tables_fit_a_narrow_terminal_without_breaking_pairs(cli):
    r = cli("linear", "--design", str(NASA), "--speed", "900rpm", columns=60)
    assert r.returncode == 0, r.stderr
    _assert_no_broken_pairs(r.stdout, 60)
    flat = " ".join(r.stdout.split())
    for pair in ("μ=0.024", "α=0.8386", "δ=0.6667", "ñ=3.05373", "n=3"):
        assert pair in r.stdout, pair
    assert "2.9665976413" in flat and "0.334212" in flat
    o = cli("orbits", "--points", "30", "--rows", "2", columns=60)
    assert o.returncode == 0, o.stderr
    _assert_no_broken_pairs(o.stdout, 60)
    assert "σ=0.30000" in o.stdout and "…" not in o.stdout  # no digits hidden
    wide = cli("orbits", "--points", "30", "--rows", "2")  # piped, no COLUMNS: 160 wide
    assert "┃" in wide.stdout and "N=1" in wide.stdout


# -- 6. the report -----------------------------------------------------------------------------
def test_report_verdicts_quick_mark_and_terms(tmp_path):
    rows = [
        Statement("a", "§1", "a number the paper quotes to three digits", 0.345, 0.3453),
        Statement("b", "§2", "one it does not reproduce", 0.345, 0.342336),
        Statement("c", "§3", "a caption's 'near' value", 0.3415, 0.341574, tolerance=1e-4),
        Statement("d", "§4", "a qualitative claim", "yes", "no", agrees=False,
                  criterion="the pair exists"),
        Statement("e", "§5", "an open claim", "narrow", "0.002"),
    ]
    assert rows[0].verdict.startswith("agrees") and "≤ 0.0005" in rows[0].verdict
    assert rows[1].verdict.startswith("differs") and "> 0.0005" in rows[1].verdict
    assert rows[2].verdict.startswith("agrees") and "0.0001" in rows[2].verdict
    assert rows[3].verdict == "differs (test: the pair exists)"
    assert rows[4].verdict.startswith("open")
    md_path, html_path = write_report(rows, tmp_path, [], 1.0, quick=True)
    md, page = md_path.read_text(), html_path.read_text()
    assert "QUICK" in md.splitlines()[0] and "QUICK" in page
    assert "| verdict |" in md and "<th>verdict</th>" in page
    assert "paper's reading" in md and "symmetric impacting orbits" in md
    for r in rows:
        assert r.verdict.replace("|", "\\|") in md  # bars escaped inside a Markdown cell
    full, _ = write_report(rows, tmp_path / ".", [], 1.0)
    assert "QUICK" not in full.read_text()


# -- 7. study grid checks ----------------------------------------------------------------------
_BASE = {"mass_ratio": 0.024, "alpha": 0.84, "delta": 0.67, "order": 3}


def _modes(grid, **extra):
    return {"analysis": "modes", "parameters": dict(_BASE),
            "grid": {**grid, "sigma": [0.1, 0.2]}, **extra}


def test_grid_with_duplicate_values_is_refused():
    with pytest.raises(SpecError, match=r"grid\.tuning .*distinct values \(3 appears"):
        parse_spec(_modes({"tuning": [3.0, 2.9, 3.0]}))
    with pytest.raises(SpecError, match=r"grid\.sigma"):
        parse_spec({"analysis": "modes", "parameters": {**_BASE, "tuning": 3.0},
                    "grid": {"sigma": {"start": 0.1, "stop": 0.1, "num": 3}}})
    design = {"blade_length": "6 in", "trough_radius": "1.031 in", "ball_radius": "0.0625 in",
              "placement": "tip", "mass_ratio": 0.024, "omega0": "282 rad/s", "order": 3}
    with pytest.raises(SpecError, match=r"grid\.hub_radius .*distinct"):
        parse_spec({"analysis": "modes", "design": design,
                    "grid": {"hub_radius": ["4 in", "101.6 mm"], "sigma": [0.1]}})


def test_execution_block_zero_is_automatic_and_documented():
    spec = parse_spec(_modes({"tuning": [2.9, 3.0]}, execution={"block": 0}))
    assert spec.block == parse_spec(_modes({"tuning": [2.9, 3.0]})).block >= 1
    with pytest.raises(SpecError, match="execution.block"):
        parse_spec(_modes({"tuning": [2.9, 3.0]}, execution={"block": -1}))
    guide = (ROOT / "docs" / "user-guide.md").read_text()
    assert "[execution] block" in guide and "`0`" in guide
    assert "0 or absent: automatic" in parse_spec.__doc__


def test_ball_radius_and_absorber_mass_gridded_together():
    design = {"blade_length": "6 in", "hub_radius": "4 in", "trough_radius": "1.031 in",
              "placement": "tip", "modal_mass": "21.9 g", "omega0": "282 rad/s", "order": 3}
    spec = parse_spec({"analysis": "modes", "design": design,
                       "grid": {"ball_radius": ["0.05 in", "0.0625 in"],
                                "absorber_mass": ["0.1 g", "0.13 g"], "sigma": [0.2]}})
    assert spec.shape == (2, 2, 1)
    p, _s = spec.parameters_at((1, 1, 0))
    assert p.mass_ratio == pytest.approx(0.13 / 21.9, rel=1e-12)
    # a real conflict between the axes and the design is still reported, with both named
    with pytest.raises(SpecError, match=r"trough_radius .*> ball_radius"):
        parse_spec({"analysis": "modes", "design": design,
                    "grid": {"ball_radius": ["0.05 in", "2 in"],
                             "absorber_mass": ["0.1 g", "0.13 g"], "sigma": [0.2]}})
