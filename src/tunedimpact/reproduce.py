"""Reproduce the paper end to end: every figure (2–11) and a report that sets each
quantitative statement of the paper beside the value tunedimpact computes.

:func:`reproduce` is what ``tunedimpact reproduce --out DIR`` runs. Each statement is a small
function returning a :class:`Statement`; the report (Markdown and HTML) lists the paper's
value, ours, the relative difference and, where they differ, why.
"""

from __future__ import annotations

import dataclasses
import html
import math
import time
from collections.abc import Callable
from pathlib import Path

import numpy as np

from .structures.parameters import Parameters

__all__ = ["Statement", "STATEMENTS", "paper_statements", "reproduce", "write_report"]

#: The paper's reference parameter set (Figs. 2, 3, 5, 8, 9).
PAPER = Parameters(mass_ratio=0.024, alpha=0.84, delta=0.67, tuning=3.007, order=3,
                   restitution=0.8, force=0.005)


@dataclasses.dataclass(frozen=True)
class Statement:
    """One quantitative statement of the paper and tunedimpact's value for it.

    Attributes
    ----------
    key : str
        Short identifier.
    where : str
        Section or figure of the paper.
    claim : str
        The statement, in our words.
    paper : float or str
        The paper's number (or a qualitative claim).
    ours : float or str
        Our computed value.
    note : str
        How ours was computed and, where the two differ, why.
    tolerance : float, optional
        For numbers: the largest |ours − paper| that still agrees. Default: half a unit in
        the last digit the paper quotes (0.345 → 5e-4), i.e. the paper's own precision.
    agrees : bool, optional
        For qualitative rows: the verdict, decided by ``criterion``; None leaves it open.
    criterion : str
        For qualitative rows: the test behind ``agrees``, shown in the verdict.
    """

    key: str
    where: str
    claim: str
    paper: float | str
    ours: float | str
    note: str = ""
    tolerance: float | None = None
    agrees: bool | None = None
    criterion: str = ""

    @property
    def relative_difference(self) -> float:
        """(ours − paper)/paper for numbers, NaN for qualitative rows."""
        if self._numeric:
            return (self.ours - self.paper) / self.paper if self.paper else math.nan
        return math.nan

    @property
    def _numeric(self) -> bool:
        return isinstance(self.paper, int | float) and isinstance(self.ours, int | float)

    @property
    def tolerance_used(self) -> float:
        """The absolute tolerance of the verdict for numbers (NaN for qualitative rows)."""
        if not self._numeric:
            return math.nan
        if self.tolerance is not None:
            return float(self.tolerance)
        # The paper's precision: half a unit in its last quoted digit.
        from decimal import Decimal

        exp = Decimal(repr(float(self.paper))).normalize().as_tuple().exponent
        return 0.5 * 10.0 ** int(exp)

    @property
    def verdict(self) -> str:
        """``"agrees (…)"``, ``"differs (…)"`` with the tolerance or criterion, or
        ``"open (qualitative; see note)"``."""
        if self._numeric:
            tol = self.tolerance_used
            diff = abs(float(self.ours) - float(self.paper))
            ok = diff <= tol
            return (f"{'agrees' if ok else 'differs'} (|Δ| = {diff:.2g} "
                    f"{'≤' if ok else '>'} {tol:.2g})")
        if self.agrees is None:
            return "open (qualitative; see note)"
        return f"{'agrees' if self.agrees else 'differs'} (test: {self.criterion})"


STATEMENTS: list[Callable[[bool, Path | None], Statement | list[Statement]]] = []


def _statement(fn):
    STATEMENTS.append(fn)
    return fn


# -- Section 5.1 / 3.2: tuning of the NASA rig --------------------------------------------
@_statement
def _tuning_from_gamma(quick: bool, out: Path | None) -> list[Statement]:
    from .structures.units import load_design

    p = Parameters.from_gamma(0.16, alpha=0.84, delta=0.67)
    rig = load_design(Path(__file__).resolve().parents[2] / "examples" / "nasa_rig_order3.toml")
    rows = [
        Statement(
            "tuning_from_gamma", "§5.1", "tuning order ñ of the NASA rig from γ = 0.16", 3.07,
            p.tuning,
            "ñ = √((α+δ)/γ), Eq. (8) (the paper cites Eq. 13). From the rounded γ = 0.16.",
        )
    ]
    prm = rig.parameters
    rows.append(Statement(
            "tuning_exact_geometry", "§5.1",
            "ñ from the rig's exact geometry (d = 1.031 − 0.0625 in, L = 6 in, R = 4 in)",
            3.07, prm.tuning,
            "Unrounded γ = 0.9685/6 = 0.1614 and δ = 0.6667 give a lower order than the "
            "paper's 3.07, which uses the rounded γ and δ.",
        ))
    return rows


@_statement
def _sigma_res(quick: bool, out: Path | None) -> list[Statement]:
    from .analysis.linear import resonance_speeds

    locked = _locked_resonance(PAPER)
    bare = float(resonance_speeds(PAPER.replace(mass_ratio=0.0), 0.01, 1.0)[0])
    return [
        Statement(
            "sigma_res", "§5.1", "primary resonance speed σ_res (nσ = ω₁₁, absorber locked)",
            0.345, locked,
            f"Root of 3σ = ω₁₁(σ) at the reference parameters. The bare blade (μ = 0) "
            f"resonates at σ = √(1/(n²−δ)) = {bare:.6f}; 0.345 lies between the two.",
        )
    ]


def _locked_resonance(p: Parameters) -> float:
    from scipy.optimize import brentq

    from .analysis.linear import locked_frequencies

    def g(s):
        w11, _w22 = locked_frequencies(p, s)
        return float(p.order * s - np.asarray(w11))

    return brentq(g, 0.05, 1.0, xtol=1e-15)


@_statement
def _no_resonance_band(quick: bool, out: Path | None) -> Statement:
    from .analysis.linear import no_resonance_band

    bands = no_resonance_band(PAPER.replace(tuning=3.0))
    edge = max(b for b in bands if b[1] >= 2.9)
    return Statement(
        "no_resonance_edge", "§3.3, Fig. 5",
        "lower edge of the band of tunings ñ < n with no linear resonance at any speed",
        2.9665, float(edge[0]),
        f"Band computed as [{edge[0]:.9f}, {edge[1]:.9f}] (upper edge ñ = n exactly).",
    )


@_statement
def _resonance_3007(quick: bool, out: Path | None) -> Statement:
    from .analysis.linear import resonance_speeds

    roots = resonance_speeds(PAPER, 0.01, 1.0)
    return Statement(
        "resonance_3007", "§4, Fig. 6",
        "speed of the linear system resonance for ñ = 3.007 (vertex of the f_cr wedge)",
        0.24, float(roots[0]),
        "det(K − (nσ)²M) = 0 has exactly one root; the paper's 0.24 is not reproduced by its "
        "own equations (0.24 would need ñ ≈ 3.032 or μ ≈ 0.0054). See docs/theory.md.",
    )


@_statement
def _fcr_2993(quick: bool, out: Path | None) -> Statement:
    from .analysis.linear import critical_force

    p = PAPER.replace(tuning=2.993)
    s = np.linspace(0.0, 0.5, 5001)
    fcr = np.asarray(critical_force(p, s))
    at_res = float(np.interp(0.345, s, fcr))
    return Statement(
        "fcr_2993", "§4, Fig. 6",
        "force below which the non-impacting response is feasible for ñ = 2.993",
        0.004, at_res,
        f"f_cr at σ = 0.345 (near resonance). f_cr is not constant: it rises from "
        f"{fcr.min():.5f} at σ = 0 to {fcr.max():.5f} at σ = 0.5, so 'f ≈ 0.004' holds near "
        "the resonance speed only.",
    )


# -- Sections 4–5: symmetric impacting orbits ------------------------------------------
@_statement
def _bifurcations(quick: bool, out: Path | None) -> list[Statement]:
    from .analysis.orbits import locate_bifurcations

    recs = locate_bifurcations(PAPER, np.linspace(0.30, 0.40, 401 if quick else 1601))
    loops = sorted(r["sigma"] for r in recs if r["kind"] == "grazing_loop")
    saddle = [r["sigma"] for r in recs if r["kind"] == "grazing_saddle_node"]
    others = ", ".join(f"{r['kind']} at σ = {r['sigma']:.10f}" for r in recs
                       if r["kind"] not in ("grazing_loop", "grazing_saddle_node"))
    rows = []
    for i, (paper, what) in enumerate(((0.3415, "first"), (0.34348, "second"))):
        rows.append(Statement(
            f"grazing_loop_{i + 1}", "§5.2, Fig. 9c/e",
            f"{what} near-resonance grazing of the orbit's interior loops with a stop",
            paper, loops[i] if len(loops) > i else "not found",
            "Tangency max|y| = 1 with ẏ = 0 inside the flight, solved by Brent's method to "
            "1e-12 in σ. The paper's values are the captions' speeds 'near' each grazing "
            "(0.3415 and 0.3416 straddle the first), so they agree within 1e-4.",
            tolerance=1e-4, agrees=False if len(loops) <= i else None,
            criterion="the grazing was not found" if len(loops) <= i else "",
        ))
    if len(loops) >= 2:
        rows.append(Statement(
            "penetration_window", "§5.2", "width of the σ window where the symmetric orbit "
            "penetrates the stops (paper: 'narrow', chaos in between)",
            "narrow", loops[1] - loops[0],
            f"The orbit is non-physical exactly on ({loops[0]:.6f}, {loops[1]:.6f}). Other "
            f"events on [0.30, 0.40]: {others}.",
            agrees=(loops[1] - loops[0]) < 0.01 * loops[0],
            criterion="narrow: width < 1 % of σ",
        ))
    rows.append(Statement(
        "grazing_saddle_node", "§4, Fig. 9f",
        "speed where the unstable impacting orbit meets the linear response (|Y| = 1)",
        0.35, saddle[0] if saddle else "not found",
        "Zero-velocity impact on the orbit branch; it coincides with the root of |Y(σ)| = 1 "
        "of the linear response. The caption's σ = 0.35 is 'near' it only loosely: at "
        "σ = 0.35, |Y| = 1.20 for f = 0.005.",
    ))
    return rows


@_statement
def _coexistence(quick: bool, out: Path | None) -> Statement:
    from .analysis.orbits import response_curve

    s = np.linspace(0.30, 0.40, 201 if quick else 2001)
    claims = []
    pair_at = {}
    for f in (0.005, 0.002):
        ds = response_curve(PAPER.replace(tuning=3.0, force=f), s)
        phys = ds["physical"].values.astype(bool)
        stab = ds["stable"].values.astype(bool)
        both = phys.all(axis=1) if phys.shape[1] >= 2 else np.zeros(len(s), bool)
        pair = both & (stab[:, 0] != stab[:, 1])
        pair_at[f] = bool(pair.any())
        if pair.any():
            claims.append(f"f = {f}: a stable/unstable physical pair for σ in "
                          f"[{s[pair].min():.4f}, {s[pair].max():.4f}]")
        else:
            claims.append(f"f = {f}: no σ with two physical orbits of opposite stability")
    return Statement(
        "coexistence_n3", "§4 (ñ = 3)",
        "a pair of symmetric impacting orbits, one stable and one unstable, coexists with the "
        "linear response over part of the speed range",
        "yes", "; ".join(claims),
        "Counted on the σ grid from the roots' non-penetration and Floquet stability.",
        agrees=pair_at[0.005],
        criterion="a stable/unstable physical pair at the paper's f = 0.005",
    )


# -- Section 5.2, Fig. 11: design trends ------------------------------------------------
def _figure_data(number: int, quick: bool, out: Path | None):
    """The data of a figure: read back from ``out`` if reproduce just wrote it."""
    import xarray as xr

    from .figures import FIGURES

    path = None if out is None else Path(out) / f"fig{number}.nc"
    if path is not None and path.exists():
        with xr.open_dataset(path) as ds:
            return ds.load()
    return FIGURES[str(number)].compute(quick=quick)


def _trend(ds, panel: str, var: str, force_dim: str, f: float):
    sub = ds.where(ds["panel"] == panel, drop=True)
    vals = sub[var].sel({force_dim: f}, method="nearest").values
    return sub, vals


@_statement
def _fig11_trends(quick: bool, out: Path | None) -> list[Statement]:
    ds = _figure_data(11, quick, out)
    rows = []
    for panel, coord, claim, want in (
        ("a", "restitution", "lower restitution e lowers the peak blade response", "increasing"),
        ("b", "mass_ratio", "a heavier absorber (higher μ) lowers the peak response", "decreasing"),
    ):
        parts = []
        for var, fdim, name in (("x_max_periodic", "force", "paper's reading"),
                                ("x_max_simulated", "sim_force", "simulated")):
            sub, vals = _trend(ds, panel, var, fdim, 0.01)
            if not np.isfinite(vals).any():
                parts.append(f"{name}: not simulated for this panel at this force")
                continue
            keys = sub[coord].values
            order = np.argsort(keys)
            v = vals[order]
            d = np.diff(v)
            mono = (d > 0).all() if want == "increasing" else (d < 0).all()
            parts.append(
                f"{name} at f = 0.01: "
                + ", ".join(f"{coord} {k:g} → " + (f"{x:.3g}" if np.isfinite(x) else "not computed")
                            for k, x in zip(keys[order], v, strict=True))
                + (" (holds)" if mono else " (does not hold monotonically)")
            )
        holds = [p.endswith("(holds)") for p in parts if "not simulated" not in p]
        rows.append(Statement(f"fig11{panel}_trend", f"§5.2, Fig. 11{panel}", claim,
                              "yes", "; ".join(parts),
                              "From the Fig. 11 data (orbit envelopes and simulated up/down "
                              "sweeps: the model's actual motion; undamped, its peak near the locked "
                              "resonance grows with the time spent there, see the theory page).",
                              agrees=bool(holds) and all(holds),
                              criterion="the trend holds monotonically in every reading "
                                        "computed"))
    parts = []
    spreads = []
    for var, fdim, name in (("x_max_periodic", "force", "paper's reading"),
                            ("x_max_simulated", "sim_force", "simulated")):
        sub, vals = _trend(ds, "c", var, fdim, 0.01)
        if not np.isfinite(vals).any():
            parts.append(f"{name}: not simulated for this panel at this force")
            continue
        spread = (np.nanmax(vals) - np.nanmin(vals)) / np.nanmean(vals)
        spreads.append(spread)
        parts.append(f"{name}: relative spread over ñ = "
                     f"{', '.join(f'{k:g}' for k in sub['tuning'].values)} is {spread:.0%} "
                     f"at f = 0.01")
    rows.append(Statement("fig11c_trend", "§5.2, Fig. 11c",
                          "the peak response is insensitive to the tuning ñ in the impacting "
                          "mode", "yes", "; ".join(parts),
                          "Spread = (max − min)/mean of x_max over the three tunings.",
                          agrees=bool(spreads) and max(spreads) <= 0.2,
                          criterion="spread ≤ 20 % in every reading computed"))
    return rows


@_statement
def _simulated_motions(quick: bool, out: Path | None) -> list[Statement]:
    from .analysis.orbits import symmetric_orbits

    rows = []
    d7 = _figure_data(7, quick, out)
    p7 = PAPER.replace(restitution=0.5, force=0.01, damping=0.01)
    orb7 = symmetric_orbits(p7, 0.17)
    def _describe(o) -> str:
        kind = ("stable" if o.stable else "unstable") + ("" if o.physical else ", penetrating")
        m = np.abs(np.asarray(o.multipliers))
        return kind + (f" (max |multiplier| = {np.max(m):.3g})" if np.isfinite(m).all() else "")

    o7 = "; ".join(_describe(o) for o in orb7) or "none"
    y = d7["y"].values
    rows.append(Statement(
        "fig7_motion", "§4, Fig. 7",
        "a symmetric periodic impacting motion (impacts alternately at y = +1 and −1) is "
        "the steady state at σ = 0.17, e = 0.5, f = 0.01, 1 % damping",
        "symmetric", f"{d7.attrs['steady_state']}, {int(d7.attrs['period_impacts'])} impact "
        f"per {int(d7.attrs['period_forcing'])} forcing period; y spans "
        f"[{y.min():.3f}, {y.max():.3f}]",
        f"Simulated from rest. The symmetric orbits there: {o7}; the model settles on a "
        "one-sided motion instead (the symmetric one is unstable).",
        agrees=bool(y.min() <= -1.0 and y.max() >= 1.0),
        criterion="the simulated motion impacts both stops",
    ))
    d10 = _figure_data(10, quick, out)
    orb = symmetric_orbits(PAPER, 0.343)
    peak_orbit = max((o.peak_x for o in orb), default=float("nan"))
    peak_sim = float(np.nanmax(np.abs(d10["x_t"].values)))
    rows.append(Statement(
        "fig10_bound", "§5.2, Fig. 10",
        "in the chaotic motion at σ = 0.343 the blade amplitude stays bounded by a value very "
        "near the peak of the underlying (penetrating) periodic orbit",
        "≈ the orbit's peak",
        f"max |x| = {peak_sim:.4g} against the orbit's peak |x| = {peak_orbit:.4g} "
        f"(ratio {peak_sim / peak_orbit:.2f})",
        f"Max |x| of the simulated x(τ) over the {int(d10.attrs['recorded_impacts'])} recorded "
        f"impacts after {int(d10.attrs['transient_impacts'])} transient ones; the orbit is the "
        "symmetric solution of the matching conditions (root 0) at the same σ. Bounded, but "
        "well below the orbit's peak rather than 'very near' it.",
        agrees=bool(abs(peak_sim / peak_orbit - 1.0) <= 0.1),
        criterion="within 10 % of the orbit's peak",
    ))
    return rows


def paper_statements(quick: bool = False, out: str | Path | None = None) -> list[Statement]:
    """Evaluate every statement in :data:`STATEMENTS`.

    Parameters
    ----------
    quick : bool
        Coarser grids where a statement needs a sweep.
    out : path, optional
        Folder where :func:`reproduce` wrote the figure data; statements that need a
        figure's data read it from there instead of computing it again.

    Returns
    -------
    list of Statement
    """
    rows: list[Statement] = []
    for fn in STATEMENTS:
        res = fn(quick, None if out is None else Path(out))
        rows.extend(res if isinstance(res, list) else [res])
    return rows


def _fmt(v) -> str:
    if isinstance(v, float):
        return f"{v:.6g}"
    return str(v)


#: What the report's terms mean (Markdown; shown above the table).
REPORT_TERMS = (
    "**verdict**: a number *agrees* when |ours − paper| is within the tolerance shown — by "
    "default half a unit in the last digit the paper quotes (its own precision), wider where "
    "the paper's number is a caption's 'near' value; a qualitative claim agrees when the "
    "criterion shown holds. "
    "**paper's reading** (Fig. 11 rows): the peak blade response read as the paper reads it — "
    "the largest peak |x| over the σ sweep of the *stable* symmetric impacting orbits, counting "
    "those that penetrate the stops (Eq. 16 violated), or of the linear response where it "
    "stays inside the stops. **stable & physical** drops the penetrating orbits; "
    "**simulated** is the peak of the model's simulated motion in up and down σ sweeps."
)


def write_report(rows: list[Statement], out_dir: str | Path, figures: list[str],
                 elapsed: float, *, quick: bool = False) -> tuple[Path, Path]:
    """Write ``report.md`` and ``report.html`` (atomically) into ``out_dir``.

    Parameters
    ----------
    rows : list of Statement
    out_dir : path
    figures : list of str
        Figure numbers written, shown as images in the report.
    elapsed : float
        Run time (s), recorded in the report.
    quick : bool
        The figures and statements were computed with ``--quick`` (coarse grids, short
        runs); the report says so in its title and first line.

    Returns
    -------
    (Path, Path)
        The Markdown and HTML files.
    """
    out = Path(out_dir)
    title = "tunedimpact: the paper reproduced" + (" (QUICK preview)" if quick else "")
    mode = ("QUICK mode (--quick): coarse grids and short simulations, a preview only; run "
            "without --quick for the reported numbers. " if quick else "")
    intro = (f"{mode}Computed by tunedimpact in {elapsed:.1f} s. Each row sets a quantitative "
             "statement of the paper beside our value; 'rel. diff.' is (ours − paper)/paper.")
    md = [f"# {title}", "", intro, "", REPORT_TERMS, "",
          "| where | statement | paper | ours | rel. diff. | verdict | note |",
          "|---|---|---|---|---|---|---|"]
    def cell(text) -> str:  # a bar inside a cell would end it
        return str(text).replace("|", "\\|")

    for r in rows:
        rd = r.relative_difference
        rds = "" if math.isnan(rd) else f"{rd:+.2%}"
        md.append(f"| {cell(r.where)} | {cell(r.claim)} | {cell(_fmt(r.paper))} | "
                  f"{cell(_fmt(r.ours))} | {rds} | {cell(r.verdict)} | {cell(r.note)} |")
    md += ["", "## Figures", ""]
    md += [f"![Figure {n}](fig{n}.png)" for n in figures]
    cells = "".join(
        f"<tr><td>{html.escape(r.where)}</td><td>{html.escape(r.claim)}</td>"
        f"<td>{html.escape(_fmt(r.paper))}</td><td>{html.escape(_fmt(r.ours))}</td>"
        f"<td>{'' if math.isnan(r.relative_difference) else f'{r.relative_difference:+.2%}'}"
        f"</td><td>{html.escape(r.verdict)}</td><td>{html.escape(r.note)}</td></tr>"
        for r in rows
    )
    figs = "".join(f'<figure><img src="fig{n}.png" alt="Figure {n}" style="max-width:100%">'
                   f"<figcaption>Figure {n}</figcaption></figure>" for n in figures)
    terms = html.escape(REPORT_TERMS).replace("*", "")
    page = (
        "<!DOCTYPE html><html><head><meta charset='utf-8'>"
        f"<title>{html.escape(title)}</title>"
        "<style>body{font-family:sans-serif;max-width:72em;margin:auto}table{border-collapse:"
        "collapse}td,th{border:1px solid #ccc;padding:4px;vertical-align:top}</style></head>"
        f"<body><h1>{html.escape(title)}</h1><p>{html.escape(intro)}</p><p>{terms}</p>"
        "<table><tr><th>where</th><th>statement</th><th>paper</th><th>ours</th>"
        f"<th>rel. diff.</th><th>verdict</th><th>note</th></tr>{cells}</table>"
        f"<h2>Figures</h2>{figs}</body></html>"
    )
    from .outputs import write_text

    paths = []
    for name, text in (("report.md", "\n".join(md) + "\n"), ("report.html", page)):
        paths.append(write_text(out / name, text))  # atomic, with the user's umask
    return paths[0], paths[1]


def reproduce(out_dir: str | Path, *, quick: bool = False,
              progress: Callable[[str], None] | None = None) -> dict[str, list[Path]]:
    """Write every registered figure and the statement report into ``out_dir``.

    The folder carries a manifest (:data:`tunedimpact.outputs.MANIFEST`) listing the files
    written there and, per figure, a digest of its inputs (figure number, ``quick``, the
    package's version and source). Running again reuses every figure whose inputs are
    unchanged and whose files exist, computes the others, and writes the report last from
    what is there; so an interrupted run resumes where it stopped, and a finished one is
    idempotent. Only files listed in the manifest (or signed by tunedimpact) are replaced.

    Parameters
    ----------
    out_dir : path
        A new folder (its parent must exist), an empty one, or one an earlier ``reproduce``
        wrote; never ``.``, ``~``, ``/`` or a folder with other files in it.
    quick : bool
        Reduced grids (for tests and previews).
    progress : callable, optional
        Called with a short description before each step.

    Returns
    -------
    dict
        ``{"figures": [...], "report": [...]}`` paths written or reused.

    Raises
    ------
    tunedimpact.outputs.OutputError
        ``out_dir`` is not a usable output folder (nothing is written).
    tunedimpact.outputs.Interrupted
        On SIGINT/SIGTERM; its ``detail`` says which figures are saved.
    """
    from .figures import FIGURES, make_figure
    from .outputs import (
        Interrupted,
        check_folder,
        interrupt_caught,
        interrupt_cause,
        read_manifest,
        write_manifest,
    )

    t0 = time.perf_counter()
    numbers = sorted(FIGURES, key=int)
    exts = ("png", "pdf", "nc")
    names = [f"fig{n}.{e}" for n in numbers for e in exts] + ["report.md", "report.html"]
    out = check_folder(out_dir, "--out", own=True, names=names)
    out.mkdir(exist_ok=True)
    manifest = read_manifest(out)
    files = set(manifest.get("files", []))
    figs = manifest.get("figures", {})
    figs = {k: v for k, v in figs.items() if isinstance(v, dict)} if isinstance(figs, dict) else {}

    def save_manifest() -> None:
        write_manifest(out, {"kind": "reproduce", "files": sorted(files), "figures": figs})

    written: dict[str, list[Path]] = {"figures": [], "report": []}
    saved: list[str] = []
    try:
        for n in numbers:
            paths = [out / f"fig{n}.{e}" for e in exts]
            digest = _figure_digest(n, quick)
            if figs.get(n, {}).get("inputs") == digest and all(p.is_file() for p in paths):
                if progress:
                    progress(f"figure {n}: inputs unchanged, files reused")
                written["figures"] += paths
                saved.append(n)
                continue
            if progress:
                progress(f"figure {n}: {FIGURES[n].title}")
            # Listed before they are written, so that a run cut between the files and the
            # manifest still knows them as ours; the digest only once all three exist.
            figs.pop(n, None)
            files.update(p.name for p in paths)
            save_manifest()
            written["figures"] += make_figure(n, out, quick=quick)
            figs[n] = {"inputs": digest}
            save_manifest()
            saved.append(n)
        if progress:
            progress("statements of the paper")
        rows = paper_statements(quick=quick, out=out)
        files.update(("report.md", "report.html"))
        save_manifest()
        written["report"] = list(write_report(rows, out, numbers, time.perf_counter() - t0,
                                              quick=quick))
    except (KeyboardInterrupt, Exception) as exc:
        # An interrupt landing in compiled code arrives as an error chained to it.
        cause = interrupt_cause(exc)
        if cause is None:
            raise
        interrupt_caught()
        which = f" ({', '.join(saved)})" if saved else ""
        raise Interrupted(
            f"{len(saved)}/{len(numbers)} figures saved in {out}{which}, the report is written "
            "last; run the same command to resume",
            getattr(cause, "code", 130),
        ) from None
    return written


def _figure_digest(number: str, quick: bool) -> str:
    """SHA-256 of what a figure's files depend on: its number, ``quick`` and the code."""
    import hashlib
    import json

    from . import __version__

    return hashlib.sha256(json.dumps(
        {"figure": str(number), "quick": bool(quick), "version": __version__,
         "source": _source_digest()}, sort_keys=True).encode()).hexdigest()


def _source_digest() -> str:
    """SHA-256 of the package's Python sources (a changed model recomputes every figure)."""
    import hashlib

    h = hashlib.sha256()
    root = Path(__file__).resolve().parent
    for path in sorted(root.rglob("*.py")):
        h.update(str(path.relative_to(root)).encode())
        h.update(path.read_bytes())
    return h.hexdigest()
