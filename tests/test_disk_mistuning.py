"""Mistuning statistics of a bladed disk: fast response, Monte Carlo study, worst case, CLI."""

from __future__ import annotations

import dataclasses
import json
import math

import numpy as np
import pytest
from _cli import run_cli

from tunedimpact import Parameters
from tunedimpact.analysis import cyclic as cy
from tunedimpact.analysis import mistuning as mt
from tunedimpact.structures.bladed_disk import Mistuning, bladed_disk
from tunedimpact.studies import study as st

P = Parameters(damping=(0.01, 0.01))
LOCKED_SIGMA = np.linspace(0.30, 0.42, 241)


def _rel(a, b):
    return float(np.max(np.abs(a - b)) / np.max(np.abs(b)))


@pytest.mark.parametrize("zeta", [0.01, 0.001])
def test_fast_response_equals_direct_solve(zeta):
    p = Parameters(damping=(zeta, 1.5 * zeta))
    disks = [bladed_disk(p, 12, 0.05, Mistuning.random(12, stiffness=0.03, seed=s))
             for s in range(3)] + [bladed_disk(p, 12, 0.05)]
    sig = np.linspace(0.1, 0.45, 400)
    idx = np.array(disks[0].free)
    for d in disks:
        # the fast forms apply (no silent fallback to the direct solve)
        x = cy._disk_matrices(d, idx, True, None, None, None)
        assert cy._modal_response(x, sig) is not None
        x = cy._disk_matrices(d, np.arange(d.ndof), False, None, None, 0.3)
        assert cy._pole_residue_response(x, sig) is not None
    for locked, d_sig in ((True, None), (True, 0.35), (False, 0.3), (False, 0.0)):
        fast = cy.disk_response(disks, sig, locked=locked, damping_sigma=d_sig)
        direct = cy.disk_response(disks, sig, locked=locked, damping_sigma=d_sig,
                                  method="direct")
        for i in range(len(disks)):
            assert _rel(fast[i], direct[i]) < 1e-10, (locked, d_sig, i)
    # a held damping matrix is the modal one of that speed: equal to the per-σ solve there
    one = cy.disk_response(disks[0], [0.3], damping_sigma=0.3)
    every = cy.disk_response(disks[0], [0.3])
    assert _rel(one, every) < 1e-12
    # mass mistuning: K₁ is not proportional to M, the direct solve answers (same numbers)
    heavy = bladed_disk(p, 12, 0.05, Mistuning.random(12, mass_ratio=0.1, seed=1))
    assert cy._modal_response(cy._disk_matrices(heavy, idx, True, None, None, None),
                              sig) is None
    np.testing.assert_array_equal(cy.disk_response(heavy, sig, locked=True),
                                  cy.disk_response(heavy, sig, locked=True, method="direct"))


def test_pole_residue_check_catches_a_wrong_expansion(monkeypatch):
    # Poles off by 1e-7 relative: the two-speed check against the direct solve must refuse
    # the expansion, and disk_response must then answer with the direct solve.
    p = Parameters(damping=(0.01, 0.015))
    disk = bladed_disk(p, 6, 0.05, Mistuning.random(6, stiffness=0.03, seed=4))
    sig = np.linspace(0.1, 0.45, 300)
    x = cy._disk_matrices(disk, np.arange(disk.ndof), False, None, None, 0.3)
    assert cy._pole_residue_response(x, sig) is not None
    eig = np.linalg.eig

    def off(a):
        mu, v = eig(a)
        return mu * (1.0 + 1e-7), v

    monkeypatch.setattr(cy.np.linalg, "eig", off)
    assert cy._pole_residue_response(x, sig) is None
    got = cy.disk_response(disk, sig, damping_sigma=0.3)
    monkeypatch.undo()
    ref = cy.disk_response(disk, sig, damping_sigma=0.3, method="direct")
    assert _rel(got, ref) < 1e-12


def _amplification(level, samples, seed, distribution="normal", n=12, kappa=0.05,
                   sig=LOCKED_SIGMA):
    return cy.mistuning_study(P, n, kappa, [level], sig, samples=samples,
                              distribution=distribution, seed=seed, locked=True
                              )["amplification"].values[0]


def test_two_seeds_agree_within_standard_errors():
    a = _amplification(0.02, 300, 0)
    b = _amplification(0.02, 300, 50_000)
    se = math.hypot(a.std(ddof=1) / math.sqrt(a.size), b.std(ddof=1) / math.sqrt(b.size))
    assert abs(a.mean() - b.mean()) < 3.0 * se
    assert 0 < se < 0.02  # the statistic is resolved, and mistuning does amplify
    assert a.mean() > 1.05 and b.mean() > 1.05


def test_locked_amplification_never_exceeds_whitehead_bound():
    # Whitehead (1966): one degree of freedom per blade, A ≤ (1 + √N)/2.
    worst = {}
    for n, kappa, level, dist, seed in ((12, 0.05, 0.02, "normal", 0),
                                        (12, 0.05, 0.10, "uniform", 1000),
                                        (24, 0.02, 0.05, "normal", 2000)):
        a = _amplification(level, 800 if n == 12 else 400, seed, dist, n, kappa)
        worst[n] = max(worst.get(n, 0.0), float(a.max()))
        assert np.all(a <= cy.whitehead_bound(n)), (n, level, float(a.max()))
        assert np.all(a > 0.9)
    assert worst[12] > 1.3 and worst[24] > 1.3  # the samples do reach well above 1


def test_worst_case_beats_monte_carlo_and_stays_below_the_bound():
    n, level = 12, 0.03
    sig = np.linspace(0.31, 0.40, 181)
    mc = cy.mistuning_study(P, n, 0.05, [level], sig, samples=200, distribution="uniform",
                            seed=7, locked=True)
    a = mc["amplification"].values[0]
    top = np.argsort(a)[-2:]
    initial = [Mistuning.random(n, stiffness=level, distribution="uniform",
                                seed=7 + int(i)).stiffness for i in top]
    w = mt.worst_case(P, n, 0.05, level, sig, starts=1, seed=3, initial=initial, maxiter=60)
    got = float(w["amplification"])
    assert np.all(np.abs(w["pattern"].values) <= level + 1e-15)
    assert got >= a.max() - 1e-12
    assert got <= w.attrs["whitehead_bound"]
    # the reported factor is that of the pattern, read with the public response
    disk = bladed_disk(P, n, 0.05, Mistuning(stiffness=w["pattern"].values))
    direct = cy.amplification([disk], bladed_disk(P, n, 0.05), sig, locked=True)
    assert float(direct["amplification"][0]) == pytest.approx(got, rel=1e-10)
    assert int(direct["blade"][0]) == int(w["blade"])


def test_worst_case_free_with_held_damping_is_the_monte_carlo_factor_of_its_pattern():
    # With the damping held at the tuned peak speed, each pattern's damping matrix is the
    # modal one of that mistuned disk (as linear_sample computes it), not the tuned disk's.
    sig = np.linspace(0.12, 0.42, 201)
    w = mt.worst_case(P, 6, 0.05, 0.03, sig, locked=False, damping="tuned_peak", starts=1,
                      seed=1, maxiter=3)
    disk = bladed_disk(P, 6, 0.05, Mistuning(stiffness=w["pattern"].values))
    r = mt.linear_sample(disk, sig, locked=False, damping="tuned_peak")
    assert r["damping_sigma"] == w.attrs["damping_sigma"]
    assert float(w["amplification"]) == pytest.approx(r["amplification"], rel=1e-10)
    assert float(w["start_amplification"][0]) >= float(w["start_initial"][0])


def _spec(samples=6, block=2, models="locked,free", **options):
    return st.parse_spec({
        "analysis": "disk_mistuning",
        "structure": {"builder": "bladed_disk", "n_blades": 6, "coupling": 0.05,
                      "zeta1": 0.01, "zeta2": 0.01, "mistuning_distribution": "normal",
                      "mistuning_seed": 40},
        "grid": {"mistuning_stiffness": [0.02],
                 "sample": {"start": 0, "stop": samples - 1, "num": samples}},
        "sweep": {"sigma": {"start": 0.12, "stop": 0.42, "num": 121}},
        "options": {"models": models, **options},
        "execution": {"block": block},
    })


def test_study_records_seeds_and_matches_the_in_memory_monte_carlo(tmp_path):
    # damping recomputed at every speed, as mistuning_study does
    ds = st.run_study(_spec(damping="every_speed"), tmp_path / "mc.zarr")
    assert ds["seed"].values[0].tolist() == [40.0 + i for i in range(6)]
    assert np.all(ds["status"].values == 0)
    sig = np.linspace(0.12, 0.42, 121)
    ref = cy.mistuning_study(P, 6, 0.05, [0.02], sig, samples=6, seed=40, locked=True)
    np.testing.assert_allclose(ds["amplification_locked"].values, ref["amplification"].values,
                               rtol=1e-10)
    np.testing.assert_array_equal(ds["blade_locked"].values, ref["blade"].values)
    s = mt.mistuning_summary(ds)
    a = ds["amplification_free"].values[0]
    np.testing.assert_allclose(s["free_percentile"].values[:, 0],
                               np.percentile(a, [50, 95, 99]), rtol=1e-12)
    assert float(s["free_stderr"][0]) == pytest.approx(a.std(ddof=1) / math.sqrt(6))


def test_study_resume_does_not_recompute_finished_samples(tmp_path, monkeypatch):
    spec = _spec(samples=8, block=2)
    an = st.ANALYSES["disk_mistuning"]
    computed = []

    def counting(structure, sigma, sweep, options):
        computed.append(mt.sample_seed(structure))
        return an.compute(structure, sigma, sweep, options)

    monkeypatch.setitem(st.ANALYSES, "disk_mistuning", dataclasses.replace(an, compute=counting))
    store = tmp_path / "resume.zarr"

    def stop_after_two_blocks(done, total):
        if done >= 4:
            raise KeyboardInterrupt

    from tunedimpact.outputs import Interrupted

    with pytest.raises(Interrupted):
        st.run_study(spec, store, progress=stop_after_two_blocks)
    first = list(computed)
    assert sorted(first) == [40, 41, 42, 43]
    computed.clear()
    resumed = st.run_study(spec, store)
    assert sorted(computed) == [44, 45, 46, 47]  # only the samples not yet stored
    fresh = st.run_study(spec, tmp_path / "fresh.zarr")
    assert resumed.identical(fresh)


def test_impacting_sample_of_the_tuned_disk_is_one_and_mistuning_localises():
    tuned = bladed_disk(P.replace(force=0.005), 4, 0.05)
    same = mt.impacting_sample(tuned, 0.36, transient_periods=100, record_periods=40)
    assert same["amplification"] == 1.0 and same["impacts"] > 0
    # the tuned wave: every blade alike (to the 64-per-period sampling of the peaks), settled
    assert same["participation"] == pytest.approx(4.0, rel=1e-3)
    assert same["localised_blades"] == 4 and same["impacting_blades"] == 4
    assert same["settled"] == 1 and same["peak_change"] <= mt.SETTLED_TOLERANCE
    mis = bladed_disk(P.replace(force=0.005), 4, 0.05,
                      Mistuning.random(4, stiffness=0.05, seed=2))
    r = mt.impacting_sample(mis, 0.36, transient_periods=100, record_periods=40)
    peaks = mt.impacting_peaks(mis, 0.36, transient_periods=100, record_periods=40)["peaks"]
    assert r["amplification"] == pytest.approx(peaks.max() / same["tuned_peak"], rel=1e-14)
    assert r["blade"] == int(np.argmax(peaks))
    # this sample localises: fewer blades carry the response, the worst one above the tuned
    assert r["participation"] < 3.0 and r["localised_blades"] < 4
    assert r["amplification"] > 1.1 and r["settled"] == 1
    # too short a transient for the least damped mode (4/(2πζ) ≈ 64 periods): not settled
    short = mt.impacting_sample(mis, 0.36, transient_periods=30, record_periods=40)
    assert short["settled"] == 0


@pytest.mark.parametrize("options,key", [
    ({"models": "locked,wobbly"}, "options.models"),
    ({"models": "impacting"}, "options.impact_sigma"),
    ({"damping": "sometimes"}, "options.damping"),
    ({"locked_damping": 1.5}, "options.locked_damping"),
])
def test_bad_study_options_name_the_key(options, key):
    with pytest.raises(st.SpecError, match=key.replace(".", r"\.")):
        _spec(**options)


def test_bad_worst_case_input_names_the_field():
    from tunedimpact.structures.parameters import ParameterError

    with pytest.raises(ParameterError, match="level"):
        mt.worst_case(P, 6, 0.05, 0.9, LOCKED_SIGMA)
    with pytest.raises(ParameterError, match="initial"):
        mt.worst_case(P, 6, 0.05, 0.02, LOCKED_SIGMA, initial=np.zeros((1, 5)))


# -- design file, command line, figure -------------------------------------------------------
EXAMPLE = "examples/bladed_disk_design.toml"


def _json(args):
    code, out, err = run_cli([*args, "--json"])
    assert code == 0, err[-2000:]
    doc = json.loads(out)
    assert doc["status"] == "ok"
    return doc


def test_design_file_disk_table_gives_the_disk():
    from pathlib import Path

    import tunedimpact as ti
    from tunedimpact.structures.units import parse_quantity

    path = Path(__file__).resolve().parent.parent / EXAMPLE
    loaded = ti.load_design(path)
    d = loaded.disk
    w0, wh = (parse_quantity(f, "angular_speed") for f in ("44.9 Hz", "49.4 Hz"))
    assert d.n_blades == 24 and d.coupling == cy_coupling(w0, wh, 24, 12)
    disk = d.structure(loaded, sample=3)
    assert disk.attrs["n_blades"] == 24 and mt.sample_seed(disk) == 3
    doc = _json(["disk", "linear", "--design", str(path)])
    assert doc["n_blades"] == 24 and doc["coupling"] == pytest.approx(d.coupling, rel=1e-15)
    doc = _json(["disk", "linear", "--design", str(path), "-N", "12", "--coupling", "0.1"])
    assert doc["n_blades"] == 12 and doc["coupling"] == 0.1  # options win over the file


def cy_coupling(w0, wh, n, h):
    from tunedimpact.structures.bladed_disk import coupling_from_frequencies

    return coupling_from_frequencies(w0, wh, n, h)


@pytest.mark.parametrize("table,key", [
    ("n_blades = 12\ncoupling = 0.05\ncolour = 1", "disk.colour"),
    ("coupling = 0.05", "disk.n_blades"),
    ("n_blades = 12", "disk.coupling"),
    ('n_blades = 12\ncoupling = 0.05\nfrequency_zero = "40 Hz"', "disk.frequency_zero"),
    ('n_blades = 12\nfrequency_zero = "40 Hz"', "disk.frequency_h"),
    ('n_blades = 12\nfrequency_zero = 40\nfrequency_h = "44 Hz"', "disk.frequency_zero"),
    ('n_blades = 12\nfrequency_zero = "40 Hz"\nfrequency_h = "38 Hz"',
     "disk.frequency_h = '38 Hz' is out of range: must be ≥ disk.frequency_zero = '40 Hz'"),
    ('n_blades = 1\nfrequency_zero = "40 Hz"\nfrequency_h = "44 Hz"', "disk.n_blades = 1"),
    ("n_blades = 12.5\ncoupling = 0.05", "disk.n_blades"),
    ('n_blades = 12\ncoupling = 0.05\nmistuning_distribution = "cauchy"',
     "disk.mistuning_distribution"),
    ("n_blades = 12\ncoupling = 0.05\nmistuning_level = 2", "disk.mistuning_level"),
])
def test_bad_disk_table_is_one_line_naming_the_key(tmp_path, table, key):
    f = tmp_path / "d.toml"
    f.write_text('[parameters]\nmass_ratio = 0.024\nalpha = 0.84\ndelta = 0.67\n'
                 f'tuning = 3.007\norder = 3\n\n[disk]\n{table}\n')
    code, out, err = run_cli(["disk", "linear", "--design", str(f)])
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert key in lines[0] and "Traceback" not in err


def test_disk_simulate_json_reports_every_blade():
    doc = _json(["disk", "simulate", "-N", "3", "--zeta1", "0.01", "--zeta2", "0.01",
                 "--speed", "0.36", "--periods", "60", "--level", "0.03", "--seed", "5"])
    assert doc["command"] == "disk simulate" and len(doc["blades"]) == 3
    disk = bladed_disk(P.replace(force=0.005), 3, 0.05,
                       Mistuning.random(3, stiffness=0.03, seed=5))
    r = mt.impacting_peaks(disk, 0.36, transient_periods=48, record_periods=12)
    assert [b["x_max"] for b in doc["blades"]] == pytest.approx(r["peaks"].tolist(), rel=1e-12)
    assert [b["impacts"] for b in doc["blades"]] == r["impacts"].tolist()
    assert doc["x_max"] == max(b["x_max"] for b in doc["blades"])
    assert doc["impacts_record"] > 0 and isinstance(doc["settled"], bool)


def test_disk_mistuning_store_resumes_and_equals_the_in_memory_run(tmp_path):
    args = ["disk", "mistuning", "-N", "6", "--level", "0.02", "--samples", "4", "--seed",
            "3", "--absorbers", "locked", "--zeta", "0.01", "--sigma-min", "0.3",
            "--sigma-max", "0.42", "--points", "61"]
    mem = _json(args)
    store = tmp_path / "mc.zarr"
    doc = _json([*args, "--out", str(store)])
    assert doc["store"] == str(store) and doc["files"] == [str(store)]
    np.testing.assert_allclose(doc["levels"][0]["amplification"],
                               mem["levels"][0]["amplification"], rtol=1e-12)
    again = _json([*args, "--out", str(store)])  # resumes: nothing left to compute
    assert again["levels"] == doc["levels"]
    ds = st.open_study(store)
    assert ds["seed"].values[0].tolist() == [3.0, 4.0, 5.0, 6.0]
    # another run into the same store: one line naming --out, the store untouched
    code, out, err = run_cli([*args[:-6], "--sigma-min", "0.3", "--sigma-max", "0.42",
                              "--points", "71", "--out", str(store)])
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith(f"error: --out = '{store}' is not valid") and "--overwrite" in err
    assert st.open_study(store)["seed"].values[0].tolist() == [3.0, 4.0, 5.0, 6.0]


def test_disk_worst_case_json():
    doc = _json(["disk", "worst-case", "-N", "6", "--zeta1", "0.01", "--level", "0.03",
                 "--samples", "40", "--starts", "1", "--sigma-min", "0.31", "--sigma-max",
                 "0.40", "--points", "91"])
    assert doc["monte_carlo_max"] <= doc["amplification"] + 1e-12
    assert doc["amplification"] <= doc["whitehead_bound"]
    assert len(doc["pattern"]) == 6 and max(map(abs, doc["pattern"])) <= 0.03 + 1e-15


@pytest.mark.parametrize("args,option", [
    (["simulate", "--speed", "0.36", "--periods", "5"], "--periods = 5"),
    (["simulate", "--speed", "0.36", "--level", "1.5"], "--level = 1.5"),
    (["simulate"], "--speed is missing"),
    (["mistuning", "--zeta1", "0.01", "--absorbers", "impacting"], "--impact-speed is missing"),
    (["mistuning", "--zeta1", "0.01", "--damping", "often"], "--damping = 'often'"),
    (["mistuning", "--zeta1", "0.01", "--figure", "pie"], "--figure = 'pie'"),
    (["mistuning", "--zeta1", "0.01", "--level", "0.1", "--level", "0.1"], "--level = "),
    (["mistuning", "--zeta1", "0.01", "--workers", "2"], "--workers = 2"),
    (["mistuning", "--zeta1", "0.01", "-N", "-3"], "--blades = -3"),
    (["simulate", "--speed", "nan"], "--speed = 'nan'"),
    (["worst-case", "--zeta1", "0.01", "--level", "0.9"], "--level = 0.9"),
    (["worst-case", "--zeta1", "0.01", "--absorbers", "impacting"], "--absorbers = "),
])
def test_bad_disk_command_input_is_one_line_with_exit_2(args, option):
    code, out, err = run_cli(["disk", *args])
    lines = err.strip().splitlines()
    assert code == 2 and out == "" and len(lines) == 1, err
    assert lines[0].startswith(f"error: {option}") and "must be" in lines[0], err


def test_amplification_distribution_figure(tmp_path):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tunedimpact.figures import disk as fd

    ds = st.run_study(_spec(samples=4, block=4), tmp_path / "f.zarr")
    fig = fd.plot_amplification_distribution(ds)
    assert len(fig.axes[0].collections) == 2  # one violin set per model
    plt.close(fig)
    mem = cy.mistuning_study(P, 6, 0.05, [0.0, 0.02], LOCKED_SIGMA, samples=5, locked=True)
    fig = fd.plot_amplification_distribution(mem)
    assert [t.get_text() for t in fig.axes[0].get_xticklabels()] == ["0", "0.02"]
    plt.close(fig)


def test_example_study_spec_parses():
    from pathlib import Path

    spec = st.load_spec(Path(__file__).resolve().parent.parent / "examples"
                        / "disk_mistuning_study.toml")
    assert spec.dims == ("mistuning_stiffness", "sample") and spec.shape == (3, 200)
    outs = spec.outputs()
    assert {"amplification_locked", "amplification_free", "amplification_impacting",
            "seed", "settled_impacting"} <= set(outs)


def test_ctrl_c_of_a_stored_monte_carlo_says_what_is_saved(tmp_path):
    # A real SIGINT to a real `tunedimpact disk mistuning --out` once a block is stored: one
    # line saying how many blocks are saved and where, exit code 130, no traceback.
    import re
    import signal
    import subprocess
    import sys
    import time

    store = tmp_path / "cc.zarr"
    proc = subprocess.Popen(
        [sys.executable, "-m", "tunedimpact", "disk", "mistuning", "-N", "8", "--zeta1", "0.01",
         "--absorbers", "free", "--samples", "2000", "--points", "401", "--out", str(store)],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    done = store / "progress" / "done" / "c"
    deadline = time.time() + 90
    while not (done.is_dir() and any(done.iterdir())):
        assert proc.poll() is None and time.time() < deadline, proc.communicate()[1]
        time.sleep(0.05)
    proc.send_signal(signal.SIGINT)
    out, err = proc.communicate(timeout=60)
    lines = [ln for ln in err.replace("\r", "\n").splitlines() if ln.strip()]
    assert proc.returncode == 130 and "Traceback" not in err, err
    m = re.fullmatch(r"interrupted: (\d+)/(\d+) blocks saved in (\S+); run the same command "
                     r"to resume", lines[-1])
    assert m, err
    assert 1 <= int(m[1]) < int(m[2]) and m[3] == str(store)
    assert len(list(done.iterdir())) == int(m[1])  # the count is what the store holds
