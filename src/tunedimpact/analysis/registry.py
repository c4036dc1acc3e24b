"""Registration of the analyses a study can run (the one bridge from analysis to studies).

The study engine (:mod:`tunedimpact.studies.study`) runs analyses by name from its registry
:data:`~tunedimpact.studies.study.ANALYSES` and imports none of them; this module, imported by
the package ``__init__``, adds the analyses of this folder to it: ``peak_response``,
``bifurcation``, ``symmetric_orbit`` and ``disk_mistuning`` (the Monte Carlo of a bladed
disk's amplification factor, :mod:`tunedimpact.analysis.mistuning`: ``[structure] builder =
"bladed_disk"`` with a ``sample`` grid axis), ``operating_point`` and ``basins`` (the
brute-force operating map and basins of attraction, :mod:`tunedimpact.analysis.operating_map`).
Each registers a check of its sweep and options (raising
:class:`~tunedimpact.studies.study.SpecError` naming the key), the outputs per point, the
compute function and its extra coordinates. ``peak_response`` and ``symmetric_orbit`` also
run on any structure with symmetric two-sided stops (a spec's ``[structure]`` table), their
outputs labelled by its coordinates (``peak_<name>``, "peak |theta|", its units);
``peak_response`` with ``method = "simulation"`` also on a structure with stops on several
coordinates (``builder = "multi_absorber_blade"`` with two or more absorbers). The
functions live at module level so that Dask workers unpickle them by their module path.
"""

from __future__ import annotations

import numpy as np

from .._labels import cf_attrs
from ..budget import MAX_PERIODS, MAX_RECORD_IMPACTS, MAX_TRANSIENT_IMPACTS
from ..structures import Structure
from ..structures.parameters import ParameterError, Parameters
from ..studies.study import Analysis, SpecError, register_analysis, register_driver_setup
from .sweeps import (
    DIRECTIONS,
    LOCKED_DAMPING,
    PEAK_GRID_TOLERANCE,
    PEAK_METHODS,
    PEAK_TOLERANCE,
    READING_STATUS,
    _peak_cases,
    bifurcation_diagram,
    peak_response,
)
from .warm import warm_kernels

#: peak_response's default impact cap per forcing period (per constrained coordinate here).
_IMPACTS_PER_PERIOD = 100


def _study_sweep_sigma(sweep: dict) -> np.ndarray:
    sig = np.asarray(sweep["sigma"], dtype=float)
    if not np.all(sig > 0) or (sig.size > 1 and not np.all(np.diff(sig) > 0)):
        raise SpecError("sweep.sigma", sig.tolist()[:4], "strictly increasing speeds > 0")
    return sig


def _peak_check(sweep: dict, options: dict) -> None:
    _study_sweep_sigma(sweep)
    fs = np.asarray(sweep["force"], dtype=float)
    if not np.all(fs >= 0):
        raise SpecError("sweep.force", fs.tolist()[:4], "force levels >= 0")
    if options["method"] not in PEAK_METHODS:
        raise SpecError("options.method", options["method"], f"one of {PEAK_METHODS}")
    if not 0.0 <= options["locked_damping"] < 1.0:
        raise SpecError("options.locked_damping", options["locked_damping"], "in [0, 1)")

    for key, lo in (("transient_periods", 1), ("record_periods", 1)):
        if not lo <= options[key] <= MAX_PERIODS:
            raise SpecError(f"options.{key}", options[key], f"an integer in [{lo}, {MAX_PERIODS}]")


def _read_coordinate(structure, method: str = "orbits") -> tuple[str, str, str]:
    """(name, unit, "what is held") of the coordinate a structure's peak response reads:
    the paper's x in ψ₀ with the absorber locked, or for another structure its first
    coordinate without stops (else the constrained one), with the constrained ones held.
    The orbit method needs one constrained coordinate with symmetric stops; the simulation
    method takes any number of them (several absorbers on one blade)."""
    if structure is None:
        return "x", "psi0", "the absorber locked"
    try:
        _cases, k = _peak_cases([structure], None, method)
    except ParameterError as exc:
        if exc.field == "method":
            raise SpecError("options.method", method, exc.allowed) from None
        raise SpecError("structure", structure.title or "<structure>",
                        f"one constrained coordinate with symmetric two-sided stops for this "
                        f"analysis ({exc})", problem="does not fit") from None
    held = ", ".join(structure.names[j] for j in structure.constrained) + " held at 0"
    return structure.names[k], structure.units[k], held


def _peak_outputs(sweep: dict, options: dict, structure=None) -> dict:
    _peak_check(sweep, options)
    nf = len(sweep["force"])
    x, unit, held = _read_coordinate(structure, options["method"])

    def a(ln: str) -> dict:
        return cf_attrs(ln, unit)

    outs = {"x_max_locked": (("force",), (nf,), a(f"peak |{x}| with {held}"))}
    if options["method"] == "orbits":
        outs["x_max_periodic"] = (("force",), (nf,), a(f"peak |{x}|, paper's reading"))
        outs["x_max_physical"] = (("force",), (nf,), a(f"peak |{x}|, stable and physical "
                                                       "orbits"))
        outs["x_max_linear"] = (("force",), (nf,), a(f"peak |{x}| of the non-impacting "
                                                     "response"))
    else:
        outs["x_max_simulated"] = (("force",), (nf,), a(f"simulated peak |{x}|"))
        outs["peak_change"] = (("force",), (nf,), cf_attrs(
            "relative change of the simulated peak from the first to the second half of the "
            "records"))
        outs["grid_change"] = (("force",), (nf,), cf_attrs(
            "relative difference of the simulated peaks over the even and the odd σ points"))
    outs["x_max_recommended"] = (("force",), (nf,), a(
        f"recommended peak |{x}|: the simulated peak where converged, NaN otherwise"))
    outs["reading_status"] = (("force",), (nf,), {
        "long_name": "status of the recommended reading", "units": "1",
        "flag_values": sorted(READING_STATUS),
        "flag_meanings": " ".join(READING_STATUS[k] for k in sorted(READING_STATUS)),
        "comment": f"converged: the simulated peaks over the two halves of each record differ "
                   f"by at most {PEAK_TOLERANCE:g} and over the even and odd σ points by at "
                   f"most {PEAK_GRID_TOLERANCE:g} of the peak, the transient lasts at least "
                   "4/(2πζ₁) periods (never undamped), no record cut short; the "
                   "orbit method recommends no number (docs/theory.md, 'Which number is the "
                   "design answer')"})
    return outs


def _peak_compute(p: Parameters | Structure, sigma, sweep: dict, options: dict) -> dict:
    # The impact log has one row per constraint (a simultaneous impact of two absorbers is
    # two), so the chatter guard is peak_response's default per constrained coordinate.
    stops = len(p.stops) if isinstance(p, Structure) else 1
    ds = peak_response(p, sweep["force"], _study_sweep_sigma(sweep), options["method"],
                       locked_damping=options["locked_damping"],
                       transient_periods=options["transient_periods"],
                       record_periods=options["record_periods"],
                       impacts_per_period=_IMPACTS_PER_PERIOD * max(stops, 1))
    return {k: ds[k].values for k in _peak_outputs(sweep, options)}


def _peak_coords(sweep: dict, options: dict) -> dict:
    return {"force": np.asarray(sweep["force"], dtype=float)}


def _bif_check(sweep: dict, options: dict) -> None:
    _study_sweep_sigma(sweep)
    if options["direction"] not in DIRECTIONS:
        raise SpecError("options.direction", options["direction"], f"one of {DIRECTIONS}")

    if not 0 <= options["transient_impacts"] <= MAX_TRANSIENT_IMPACTS:
        raise SpecError("options.transient_impacts", options["transient_impacts"],
                        f"an integer in [0, {MAX_TRANSIENT_IMPACTS}]")
    if not 3 <= options["record_impacts"] <= MAX_RECORD_IMPACTS:
        raise SpecError("options.record_impacts", options["record_impacts"],
                        f"an integer in [3, {MAX_RECORD_IMPACTS}]")


def _bif_outputs(sweep: dict, options: dict) -> dict:
    _bif_check(sweep, options)
    nd = 2 if options["direction"] == "both" else 1
    ns = len(sweep["sigma"])
    nr = options["record_impacts"]
    per = (("sweep", "sigma"), (nd, ns))
    return {
        "x": (("sweep", "sigma", "point"), (nd, ns, nr),
              cf_attrs("blade angle x at impacts at y = +1", "psi0")),
        "n_points": (*per, cf_attrs("Poincaré points recorded")),
        "chatter": (*per, cf_attrs("chatter in the window (0/1)")),
        "sticking": (*per, cf_attrs("sticking in the window (0/1)")),
        "lyapunov": (*per, cf_attrs("largest Lyapunov exponent", "1/T")),
        "x_spread": (*per, cf_attrs("max - min of the Poincaré x", "psi0")),
    }


def _bif_compute(p: Parameters, sigma, sweep: dict, options: dict) -> dict:
    ds = bifurcation_diagram(p, _study_sweep_sigma(sweep), options["direction"],
                             options["transient_impacts"], options["record_impacts"])
    return {k: ds[k].values.astype(float) for k in _bif_outputs(sweep, options)}


def _bif_coords(sweep: dict, options: dict) -> dict:
    # Only numeric extra axes can be stored (f8); the sweep order is up, down for "both".
    return {"sigma": np.asarray(sweep["sigma"], dtype=float),
            "point": np.arange(options["record_impacts"], dtype=float)}


def _orbit_outputs(sweep: dict, options: dict, structure=None) -> dict:
    b = (("branch",), (2,))
    if structure is not None:
        return _structure_orbit_outputs(structure)
    return {
        "peak_x": (*b, cf_attrs("peak |x| over the cycle", "psi0")),
        "x0": (*b, cf_attrs("x just after the impact at y = +1", "psi0")),
        "phase": (*b, cf_attrs("forcing phase nστ₀ mod 2π", "rad")),
        "peak_y": (*b, cf_attrs("peak |y| (> 1: penetrating)", "psi0")),
        "physical": (*b, cf_attrs("non-penetrating and sign conditions (0/1)")),
        "stable": (*b, cf_attrs("Floquet-stable (0/1)")),
        "max_multiplier": (*b, cf_attrs("largest Floquet multiplier modulus")),
        "X_linear": ((), (), cf_attrs("non-impacting |X|", "psi0")),
        "f_cr": ((), (), cf_attrs("impact threshold f_cr")),
    }


def _structure_orbit_outputs(structure) -> dict:
    """The symmetric-orbit outputs of any symmetric structure, one variable per coordinate
    named and labelled by it (``peak_<name>``, ``Z_linear_<name>``); for the paper's blade
    these names would be peak_x, peak_y."""
    from .structural_orbits import check_symmetric

    try:
        j, _b = check_symmetric(structure)
    except ParameterError as exc:
        raise SpecError("structure", structure.title or "<structure>",
                        f"one constrained coordinate with symmetric two-sided stops for this "
                        f"analysis ({exc})", problem="does not fit") from None
    b = (("branch",), (2,))
    cj, uj = structure.names[j], structure.units[j]
    outs = {f"peak_{nm}": (*b, cf_attrs(f"peak |{nm}| over the cycle", un))
            for nm, un in zip(structure.names, structure.units, strict=True)}
    outs.update({
        "phase": (*b, cf_attrs(f"forcing phase ωτ₀ mod 2π at the impact at {cj} = +b", "rad")),
        "v": (*b, cf_attrs(f"velocity of {cj} just before the impact at {cj} = −b")),
        "loop": (*b, cf_attrs(f"largest |{cj}| at an interior stationary point", uj)),
        "physical": (*b, cf_attrs("non-penetrating and sign conditions (0/1)")),
        "stable": (*b, cf_attrs("Floquet-stable (0/1)")),
        "max_multiplier": (*b, cf_attrs("largest Floquet multiplier modulus")),
        "a_cr": ((), (), cf_attrs(f"critical forcing amplitude b/|Z_{cj}| (impacts above it)")),
    })
    outs.update({f"Z_linear_{nm}": ((), (), cf_attrs(f"non-impacting amplitude |{nm}|", un))
                 for nm, un in zip(structure.names, structure.units, strict=True)})
    return outs


def _structure_orbit_compute(st: Structure, sigma, options: dict) -> dict:
    from .orbits import response_curve

    ds = response_curve(st, [sigma], period=options["period"]).isel(sigma=0)
    out = {k: ds[k].values.astype(float) for k in ("phase", "v", "loop", "physical",
                                                     "stable", "max_multiplier")}
    for i, nm in enumerate(st.names):
        out[f"peak_{nm}"] = ds["peak"].values[:, i].astype(float)
        out[f"Z_linear_{nm}"] = float(ds["Z_linear"].values[i])
    out["a_cr"] = float(ds["a_cr"])
    return out


def _orbit_compute(p: Parameters | Structure, sigma, sweep: dict, options: dict) -> dict:
    from .orbits import response_curve

    if not sigma or sigma <= 0:
        raise ParameterError("sigma", sigma, "> 0 for impacting orbits")
    if isinstance(p, Structure):
        return _structure_orbit_compute(p, sigma, options)
    ds = response_curve(p, [sigma], period=options["period"]).isel(sigma=0)
    out = {k: ds[k].values.astype(float) for k in ("peak_x", "x0", "phase", "peak_y",
                                                     "physical", "stable", "max_multiplier")}
    out["X_linear"] = float(ds["X_linear"])
    out["f_cr"] = float(ds["f_cr"])
    return out


# -- disk_mistuning: Monte Carlo over mistuning samples of a bladed disk -------------------
_MC_MODELS = ("locked", "free", "impacting")


def _mc_models(options: dict) -> tuple[str, ...]:
    names = tuple(m.strip() for m in str(options["models"]).split(",") if m.strip())
    if not names or any(m not in _MC_MODELS for m in names) or len(set(names)) != len(names):
        raise SpecError("options.models", options["models"],
                        f"a comma-separated list of distinct models from {', '.join(_MC_MODELS)}")
    return names


def _mc_check(sweep: dict, options: dict) -> tuple[str, ...]:
    from .mistuning import DAMPING_MODES

    models = _mc_models(options)
    _study_sweep_sigma(sweep)
    z = options["locked_damping"]
    if not (z == -1.0 or 0.0 <= z < 1.0):
        raise SpecError("options.locked_damping", z, "in [0, 1), or -1 for the disk's ζ₁")
    if options["damping"] not in DAMPING_MODES:
        raise SpecError("options.damping", options["damping"], f"one of {DAMPING_MODES}")
    if options["damping"] == "fixed" and not 0.0 <= options["damping_sigma"] <= 1e6:
        raise SpecError("options.damping_sigma", options["damping_sigma"],
                        "a speed σ in [0, 1e6] with damping = fixed")
    if "impacting" in models:
        if not 0.0 < options["impact_sigma"] <= 1e6:
            raise SpecError("options.impact_sigma", options["impact_sigma"],
                            "the speed σ in (0, 1e6] of the impacting simulations")
        for key, lo in (("transient_periods", 0), ("record_periods", 2),
                        ("impacts_per_period", 1)):
            if not lo <= options[key] <= MAX_PERIODS:
                raise SpecError(f"options.{key}", options[key],
                                f"an integer in [{lo}, {MAX_PERIODS}]")
    return models


def _mc_outputs(sweep: dict, options: dict, structure=None) -> dict:
    models = _mc_check(sweep, options)
    if structure is None or structure.attrs.get("structure") != "bladed_disk" or \
            structure.attrs.get("sector") != "paper_blade":
        raise SpecError("structure.builder", None if structure is None else
                        structure.attrs.get("structure"),
                        'bladed_disk for analysis "disk_mistuning" (with [grid] sample = … '
                        "for the samples)")
    if "locked" in models and not structure.stops:
        raise SpecError("options.models", options["models"], "without locked for a disk "
                        "without absorbers")
    s = ((), ())
    outs = {"seed": (*s, cf_attrs("seed of the sample's mistuning (-1: not random)"))}
    what = {"locked": "absorbers locked (linear)", "free": "absorbers free (linear)",
            "impacting": f"impacting, simulated at σ = {options['impact_sigma']:g}"}
    for m in models:
        outs[f"amplification_{m}"] = (*s, cf_attrs(
            f"amplification factor, {what[m]}: largest blade |x_j| over the tuned disk's"))
        outs[f"blade_{m}"] = (*s, cf_attrs(f"blade of the largest response, {what[m]}"))
        outs[f"participation_{m}"] = (*s, cf_attrs(
            f"blades carrying the peak response (Σx²)²/Σx⁴, {what[m]}"))
        outs[f"localised_blades_{m}"] = (*s, cf_attrs(
            f"fewest blades holding 90 % of the peak energy, {what[m]}"))
        outs[f"tuned_peak_{m}"] = (*s, cf_attrs(f"tuned disk's largest |x_j|, {what[m]}",
                                                "psi0"))
        if m != "impacting":
            outs[f"sigma_peak_{m}"] = (*s, cf_attrs(f"speed of the largest response, "
                                                    f"{what[m]}", "omega0"))
    if "impacting" in models:
        outs["peak_change_impacting"] = (*s, cf_attrs(
            "relative change of the largest |x_j| from the first to the second half of the "
            "record (the larger of the sample's and the tuned disk's)"))
        outs["settled_impacting"] = (*s, cf_attrs(
            "both records settled: halves within 2 %, none cut short, transient at least "
            "4/(2πζ) periods (0/1)"))
        outs["impacts_impacting"] = (*s, cf_attrs("impacts in the record, all absorbers"))
        outs["absorbers_impacting"] = (*s, cf_attrs("absorbers that impacted in the record"))
    return outs


def _mc_compute(st, sigma, sweep: dict, options: dict) -> dict:
    from .mistuning import impacting_sample, linear_sample, sample_seed, tuned_disk

    models = _mc_models(options)
    tuned = tuned_disk(st)
    z = None if options["locked_damping"] == -1.0 else options["locked_damping"]
    out: dict = {"seed": float(sample_seed(st))}
    for m in models:
        if m == "impacting":
            r = impacting_sample(st, options["impact_sigma"],
                                 transient_periods=options["transient_periods"],
                                 record_periods=options["record_periods"],
                                 impacts_per_period=options["impacts_per_period"], tuned=tuned)
            out.update({"peak_change_impacting": r["peak_change"],
                        "settled_impacting": r["settled"],
                        "impacts_impacting": r["impacts"],
                        "absorbers_impacting": r["impacting_blades"]})
        else:
            r = linear_sample(st, _study_sweep_sigma(sweep), locked=m == "locked",
                              zeta=z if m == "locked" else None, damping=options["damping"],
                              damping_sigma=options["damping_sigma"], tuned=tuned)
            out[f"sigma_peak_{m}"] = r["sigma_peak"]
        for k in ("amplification", "blade", "participation", "localised_blades", "tuned_peak"):
            out[f"{k}_{m}"] = float(r[k])
    return out


def _register() -> None:
    register_analysis(Analysis(
        "peak_response", _peak_compute, _peak_outputs, needs_sigma=False,
        options={"method": "orbits", "locked_damping": LOCKED_DAMPING,
                 "transient_periods": 800, "record_periods": 200},
        coords=_peak_coords, sweep_keys=("sigma", "force"), structures=True,
    ))
    register_analysis(Analysis(
        "bifurcation", _bif_compute, _bif_outputs, needs_sigma=False,
        options={"direction": "both", "transient_impacts": 2000, "record_impacts": 200},
        coords=_bif_coords, sweep_keys=("sigma",),
    ))
    register_analysis(Analysis(
        "symmetric_orbit", _orbit_compute, _orbit_outputs, needs_sigma=True,
        options={"period": 1}, coords=None, structures=True,
    ))
    register_analysis(Analysis(
        "disk_mistuning", _mc_compute, _mc_outputs, needs_sigma=False,
        options={"models": "locked,free", "locked_damping": -1.0, "damping": "every_speed",
                 "damping_sigma": 0.0, "impact_sigma": 0.0, "transient_periods": 800,
                 "record_periods": 200, "impacts_per_period": 100},
        coords=None, sweep_keys=("sigma",), structures=True,
    ))
    _register_maps()


def _map_check(options: dict) -> None:
    from .orbits import check_period

    if not 0 <= options["transient_impacts"] <= MAX_TRANSIENT_IMPACTS:
        raise SpecError("options.transient_impacts", options["transient_impacts"],
                        f"an integer in [0, {MAX_TRANSIENT_IMPACTS}]")
    if not 4 <= options["record_impacts"] <= MAX_RECORD_IMPACTS:
        raise SpecError("options.record_impacts", options["record_impacts"],
                        f"an integer in [4, {MAX_RECORD_IMPACTS}]")
    try:
        check_period(options["period"])
    except ParameterError as exc:
        raise SpecError("options.period", options["period"], exc.allowed) from None


def _map_outputs(sweep: dict, options: dict, structure=None) -> dict:
    from .operating_map import _op_outputs

    _map_check(options)
    return _op_outputs(sweep, options, structure)


def _basins_outputs(sweep: dict, options: dict, structure=None) -> dict:
    from .operating_map import _basin_outputs

    _map_check(options)
    return _basin_outputs(sweep, options, structure)


def _register_maps() -> None:
    """The brute-force operating map and basins (tunedimpact.analysis.operating_map)."""
    from .operating_map import _basin_compute, _basin_coords, _op_compute, _op_coords

    opts = {"transient_impacts": 1000, "record_impacts": 200, "period": 1}
    register_analysis(Analysis(
        "operating_point", _op_compute, _map_outputs, needs_sigma=True,
        options=dict(opts), coords=_op_coords, structures=True,
    ))
    register_analysis(Analysis(
        "basins", _basin_compute, _basins_outputs, needs_sigma=True, options=dict(opts),
        coords=_basin_coords, sweep_keys=("y0", "ydot0"), structures=True,
    ))


_register()
# Before a study's blocks go to worker processes the driver compiles (or loads) the numba
# kernels once, so that the workers only read the cache (tunedimpact.analysis.warm).
register_driver_setup(warm_kernels)
