"""Linear design check of the NASA rig absorber (paper Sections 3 and 5.1).

From the physical design file: where is the linear resonance of order n, does the tuning
avoid it, and from what force on must the absorber impact at the operating speed?

    python examples/linear_design_check.py [--design FILE] [--out DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import tunedimpact as ti


def main(argv: list[str] | None = None) -> dict[str, float]:
    here = Path(__file__).parent
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--design", type=Path, default=here / "nasa_rig_order3.toml")
    ap.add_argument("--out", type=Path, default=Path("."))
    args = ap.parse_args(argv)

    rig = ti.load_design(args.design)
    p, design = rig.parameters, rig.design
    print(f"tuning order ñ = {p.tuning:.4f} for excitation order n = {p.order:g}")

    res = ti.resonance_speeds(p, 0.01, 2.0)
    for s in res:
        rpm = ti.speed_from_sigma(s, design, unit="rpm") if design else float("nan")
        print(f"linear resonance of order {p.order:g}: σ = {s:.6f} ({rpm:.1f} rpm)")
    if res.size == 0:
        print("no linear resonance of this order at any speed")
    band = ti.no_resonance_band(p)
    print("tunings with no resonance at any speed:",
          ", ".join(f"[{a:.5f}, {b:.5f}]" for a, b in band))

    result = {"tuning": p.tuning, "resonance_sigma": float(res[0]) if res.size else np.nan}
    for s in rig.sigmas:
        fcr = float(ti.critical_force(p, s))
        print(f"at σ = {s:.4f}: impacts must occur above f_cr = {fcr:.5f} "
              f"(design force f = {p.force:.5f}: {'impacting' if p.force > fcr else 'linear'})")
        result[f"fcr_{s:.4f}"] = fcr

    ds = ti.linear_response(p, np.linspace(0.05, 0.6, 1101))
    args.out.mkdir(parents=True, exist_ok=True)
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6, 3.5))
    for name in ("X", "Y"):
        if name in ds:
            ax.semilogy(ds["sigma"], np.abs(ds[name]), label=f"|{name}|")
    ax.semilogy(ds["sigma"], ds["X_locked_abs"], "k:", label="|x|, absorber locked")
    ax.axhline(1.0, color="0.5", lw=0.8, ls="--", label="stop |y| = 1")
    ax.set_xlabel("σ")
    ax.set_ylabel("amplitude")
    ax.legend()
    fig.tight_layout()
    fig.savefig(args.out / "linear_design_check.png", dpi=120)
    print(f"wrote {args.out / 'linear_design_check.png'}")
    return result


if __name__ == "__main__":
    main()
