"""Fuzz the command line: random option values end in exit 0 or 2, never a traceback.

The CLI runs in-process (``tunedimpact.cli.main``) with random values for each option of
each subcommand: huge, negative, NaN, inf, empty, garbage text. Every outcome must be a
normal exit (0) or one ``error:`` line (exit 2); a traceback or any other exit code fails.

The strategies draw *invalid* values freely but *valid* values only from a range that runs
quickly: a valid large size (a million σ points, 10⁸ impacts, a 10⁻⁹ Δτ) is a real long
job, bounded and announced by the limits of :mod:`tunedimpact.budget` (tested in
``test_cli_limits.py``), not something to run hundreds of times here.
"""

from __future__ import annotations

import math
import os

from _cli import run_cli
from hypothesis import HealthCheck, assume, given, settings
from hypothesis import strategies as st

from tunedimpact.studies.study import MAX_AXIS

SETTINGS = dict(deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture,
                                                      HealthCheck.too_slow])

#: Text no option accepts as a number.
GARBAGE = st.one_of(
    st.sampled_from(["", " ", "abc", "1,2", "0x10", "1e", "--", "-", "None", "½", "1/0",
                     "3/2", "1_000", "1e999", "-1e999", "nan", "-inf", "inf", "\t"]),
    st.text(max_size=6),
)


def _float_text(x: float) -> str:
    return repr(x) if math.isfinite(x) else str(x)


#: Any float (including NaN, ±inf, subnormals and ±1e308) as text, or garbage.
ANY_FLOAT = st.one_of(st.floats(allow_nan=True, allow_infinity=True).map(_float_text), GARBAGE)


def size(quick_max: int, lo: int = 0):
    """A size option's text: invalid (negative, huge, garbage) or valid and small.

    Valid values above ``quick_max`` are real long jobs (within the documented bounds) and
    are left out; values past the bounds must be refused at once, so they are drawn freely.
    """
    return st.one_of(
        st.integers(max_value=lo - 1).map(str),
        st.integers(min_value=lo, max_value=quick_max).map(str),
        st.integers(min_value=10**9, max_value=10**40).map(str),
        ANY_FLOAT,
    )


#: Parameter overrides shared by the physics commands (values as text).
PARAMETER_OPTIONS = {
    "--mass-ratio": ANY_FLOAT, "--alpha": ANY_FLOAT, "--delta": ANY_FLOAT,
    "--tuning": ANY_FLOAT, "--gamma": ANY_FLOAT, "--restitution": ANY_FLOAT,
    "--force": ANY_FLOAT, "--zeta1": ANY_FLOAT, "--zeta2": ANY_FLOAT,
    "--order": st.one_of(ANY_FLOAT, st.sampled_from(["3/2", "1/3", "0/1", "-3/2", "1e6"])),
    "--impact-law": st.one_of(st.sampled_from(["paper", "pivot", "PAPER", ""]), GARBAGE),
}


def check(args: list[str]) -> None:
    """The outcome of ``args`` is exit 0, or exit 2 with an ``error:`` line; no traceback."""
    code, out, err = run_cli(args)
    text = out + err
    assert "Traceback" not in text, (args, text[-3000:])
    assert code in (0, 2), (args, code, text[-3000:])
    if code == 2:
        assert any(line.startswith("error:") for line in err.splitlines()), (args, err)


def overrides(options: dict, most: int = 3):
    """A few (option, value) pairs drawn from ``options``."""
    names = sorted(options)
    return st.lists(st.sampled_from(names), min_size=1, max_size=most, unique=True).flatmap(
        lambda chosen: st.tuples(*[st.tuples(st.just(n), options[n]) for n in chosen]))


def flatten(pairs) -> list[str]:
    return [token for pair in pairs for token in pair]


# -- linear: every parameter option, the search range and speeds -------------------------
LINEAR = {**PARAMETER_OPTIONS, "--sigma-min": ANY_FLOAT, "--sigma-max": ANY_FLOAT,
          "--speed": st.one_of(ANY_FLOAT, st.sampled_from(["900rpm", "94 rad/s", "1 rpm"]))}


@settings(max_examples=60, **SETTINGS)
@given(pairs=overrides(LINEAR, most=4), as_json=st.booleans())
def test_fuzz_linear(pairs, as_json):
    check(["linear", *flatten(pairs)] + (["--json"] if as_json else []))


# -- simulate ------------------------------------------------------------------------------
#: A valid --t-end is kept to τ ≤ 100 and --dense-dt to ≥ 0.05 (≤ 2,000 samples): a run
#: that does not impact (f below f_cr) otherwise goes on to the step budget (10⁷ crossing
#: steps, ~5 s), and a fine Δτ is a legitimately large trajectory (up to 5·10⁷ samples).
SIMULATE = {
    "--sigma": st.one_of(ANY_FLOAT, st.sampled_from(["0.33", "900rpm", "0", "1e6"])),
    "--impacts": size(300, lo=1),
    "--transient": size(100),
    "--t-end": st.one_of(st.floats(min_value=1e-9, max_value=100).map(repr),
                         ANY_FLOAT.filter(lambda s: not _is_valid_float(s, 100, math.inf))),
    "--initial": st.one_of(GARBAGE, st.lists(ANY_FLOAT, min_size=0, max_size=5).map(",".join)),
    "--stick-velocity": ANY_FLOAT,
    "--dense-dt": st.one_of(st.floats(min_value=0.05, max_value=1e300).map(repr),
                            ANY_FLOAT.filter(lambda s: not _is_valid_float(s, 0, 0.05))),
    "--plot": st.one_of(st.sampled_from(["phase", "time", "poincare"]), GARBAGE),
}


def _as_float(text: str) -> float:
    try:
        return float(text)
    except ValueError:
        return math.nan


def _starts_cluster(text: str) -> bool:
    """``--workers text`` would start an embedded Dask cluster (0 or 2 and more workers)."""
    try:
        n = int(text)
    except ValueError:
        return False
    return n == 0 or 2 <= n <= 4 * (os.cpu_count() or 1)


def _is_valid_float(text: str, lo: float, hi: float) -> bool:
    """``text`` is a finite number in (lo, hi) (a value that would run, and maybe long)."""
    v = _as_float(text)
    return math.isfinite(v) and lo < v < hi


@settings(max_examples=60, **SETTINGS)
@given(pairs=overrides(SIMULATE), params=overrides(PARAMETER_OPTIONS, most=1),
       with_params=st.booleans(), as_json=st.booleans())
def test_fuzz_simulate(tmp_path, pairs, params, with_params, as_json):
    args = ["simulate", "--impacts", "200", "--t-end", "100", "--png", str(tmp_path / "s.png")]
    args += flatten(pairs) + (flatten(params) if with_params else [])
    # Later occurrences of an option win, so a fuzzed --t-end or --impacts replaces the base;
    # a fuzzed parameter set that does not impact is still bounded by the base τ span unless
    # --t-end itself is fuzzed (then to τ ≤ 100, see SIMULATE).
    check(args + (["--json"] if as_json else []))


# -- orbits --------------------------------------------------------------------------------
ORBITS = {**PARAMETER_OPTIONS, "--sigma-min": ANY_FLOAT, "--sigma-max": ANY_FLOAT,
          "--points": size(100, lo=2), "--period": size(999, lo=1), "--rows": size(50, lo=1)}


@settings(max_examples=40, **SETTINGS)
@given(pairs=overrides(ORBITS), as_json=st.booleans())
def test_fuzz_orbits(pairs, as_json):
    check(["orbits", "--points", "20", *flatten(pairs)] + (["--json"] if as_json else []))


# -- bifurcation ---------------------------------------------------------------------------
#: Sizes are kept to ≤ 3 σ points and ≤ 60 impacts per σ when valid: each σ is a run.
BIFURCATION = {
    "--sigma-min": ANY_FLOAT, "--sigma-max": ANY_FLOAT, "--points": size(3, lo=1),
    "--transient": size(50), "--record": size(10, lo=3),
    "--direction": st.one_of(st.sampled_from(["up", "down", "both"]), GARBAGE),
}


@settings(max_examples=30, **SETTINGS)
@given(pairs=overrides(BIFURCATION), params=overrides(PARAMETER_OPTIONS, most=1),
       with_params=st.booleans(), as_json=st.booleans())
def test_fuzz_bifurcation(pairs, params, with_params, as_json):
    args = ["bifurcation", "--sigma-min", "0.33", "--sigma-max", "0.34", "--points", "2",
            "--transient", "20", "--record", "5", "--direction", "up", "--no-lyapunov"]
    args += flatten(pairs) + (flatten(params) if with_params else [])
    check(args + (["--json"] if as_json else []))


# -- peak ------------------------------------------------------------------------------------
#: Valid sizes are kept to the smallest job (2 speeds, a few periods): each speed and force
#: is a simulated up and down sweep.
PEAK = {
    "--speed-min": ANY_FLOAT, "--speed-max": ANY_FLOAT, "--points": size(3, lo=2),
    "--cluster-points": size(2), "--transient": size(5, lo=1), "--record": size(5, lo=2),
    "--tolerance": ANY_FLOAT, "--grid-tolerance": ANY_FLOAT,
    "--impacts-per-period": size(20, lo=1),
    "--forces": st.one_of(ANY_FLOAT, st.sampled_from(["0.005,0.01", "1 N", "0.01,", ","])),
}


@settings(max_examples=25, **SETTINGS)
@given(pairs=overrides(PEAK), as_json=st.booleans())
def test_fuzz_peak(pairs, as_json):
    args = ["peak", "--speed-min", "0.33", "--speed-max", "0.34", "--points", "2",
            "--cluster-points", "0", "--transient", "1", "--record", "2", "--forces", "0.005"]
    check(args + flatten(pairs) + (["--json"] if as_json else []))


# -- study: random spec values -------------------------------------------------------------
TOML_VALUE = st.one_of(
    st.integers(min_value=-10**20, max_value=10**20).map(str),
    st.floats(allow_nan=True, allow_infinity=True).map(
        lambda x: "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf") if math.isinf(x)
        else repr(x)),
    st.sampled_from(['"abc"', "true", "[]", "{}", '""', "[1, 2]", '"3 in"', "0", "-1"]),
)
#: A valid axis length is kept to ≤ 12 points: a larger grid is a real (long) study, and
#: past MAX_AXIS it must be refused at once.
NUM = st.one_of(st.integers(min_value=1, max_value=12).map(str),
                TOML_VALUE.filter(lambda s: not (s.isdigit() and 12 < int(s) <= MAX_AXIS)))


@settings(max_examples=25, **SETTINGS)
@given(start=TOML_VALUE, stop=TOML_VALUE, num=NUM, num2=NUM, block=TOML_VALUE,
       which=st.sampled_from(["start", "stop", "num", "num2", "block", "all"]),
       workers=st.one_of(st.just("1"), st.integers(max_value=-1).map(str),
                         st.integers(min_value=10**6, max_value=10**30).map(str),
                         GARBAGE.filter(lambda s: not _starts_cluster(s))),
       fuzz_workers=st.booleans(), as_json=st.booleans())
def test_fuzz_study_spec(tmp_path, start, stop, num, num2, block, which, workers,
                         fuzz_workers, as_json):
    # One or all of the spec's values is random, the rest valid, so that the check of each
    # value is reached. --workers is 1 when valid: 0 or > 1 starts a Dask cluster (seconds).
    vals = {"start": "0.01", "stop": "0.03", "num": "3", "num2": "4", "block": "0"}
    if which == "all":
        vals = {"start": start, "stop": stop, "num": num, "num2": num2, "block": block}
    else:
        vals[which] = {"start": start, "stop": stop, "num": num, "num2": num2,
                       "block": block}[which]
    spec = tmp_path / "spec.toml"
    spec.write_text(
        'analysis = "modes"\n[grid]\n'
        f"mass_ratio = {{ start = {vals['start']}, stop = {vals['stop']}, num = {vals['num']} }}\n"
        f"sigma = {{ start = 0.1, stop = 0.5, num = {vals['num2']} }}\n"
        f"[execution]\nblock = {vals['block']}\n")
    store = tmp_path / f"s{abs(hash((start, stop, num, num2, block, which)))}.zarr"
    args = ["study", str(spec), "--out", str(store), "--workers",
            workers if fuzz_workers else "1"]
    check(args + (["--json"] if as_json else []))


# -- figure and the root command -----------------------------------------------------------
@settings(max_examples=30, **SETTINGS)
@given(number=GARBAGE.filter(lambda s: not _is_valid_float(s, 1, 12)))
def test_fuzz_figure_number(tmp_path, number):
    # Valid figure numbers are left out: each is a real computation of seconds to minutes.
    check(["figure", number, "--out", str(tmp_path / "figs")])


@settings(max_examples=30, **SETTINGS)
@given(tokens=st.lists(st.one_of(GARBAGE, st.sampled_from(
    ["--version", "--json", "--points", "linear", "simulate", "orbits", "study", "figure",
     "bifurcation", "reproduce", "--no-such-option"])), min_size=1, max_size=3))
def test_fuzz_root_tokens(tokens):
    # reproduce and figure with valid arguments compute the paper's figures (minutes).
    assume("reproduce" not in tokens and "figure" not in tokens)
    check(tokens)
