"""Linearising the plant and the closed loop with ``control.linearize``.

1. The continuous unicycle of eq. (1) (``continuous_plant_block``), linearised by
   ``control.linearize`` at a point of the reference, against its analytic Jacobian.
2. The sampled closed loop of Fig. 3 (``wmrctl.closed_loop``, a discrete python-control
   interconnection), linearised about perfect tracking (``sampled_error_map`` calls
   ``control.linearize`` on the loop itself): the largest eigenvalue magnitude rho of its
   one-sample error map against the sample time dt. rho > 1 means the sampled loop is locally
   unstable: the dt at which each controller loses stability.

Saves ``linearize_rho.png``. Run: ``python examples/linearize_loop.py [--out DIR] [--quick]``.
"""

import argparse
from pathlib import Path

import control as ct
import numpy as np

import wmrctl
from wmrctl.reporting import plots
from wmrctl.systems.blocks import continuous_plant_block
from wmrctl.systems.stability import at_sample_time, sampled_error_map, spectral_radius

params = {
    "t_point": 7.5,  # s, the point of the reference where the loop is linearised
    # s, the sample times compared
    "dts": [0.01, 0.05, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0, 1.2, 1.4, 1.6, 1.8, 2.0],
}


def plant_check(scenario, t):
    """``control.linearize`` of eq. (1) against its analytic Jacobian at the reference at t."""
    delta = scenario.plant.uncertainty
    plant = continuous_plant_block({"plant_uncertainty": delta})
    sample = wmrctl.with_overrides(scenario, {"simulation.duration": 2 * t})
    r = _reference(sample)(np.array([t])).stacked()[0]  # x_r, y_r, theta_r, v_r, w_r
    x0, u0 = r[0:3], [r[3], r[4], 0.0, 0.0, 0.0]
    lin = ct.linearize(plant, x0, u0)
    v = (1 + delta) * r[3]
    a_exact = np.array([[0, 0, -v * np.sin(r[2])], [0, 0, v * np.cos(r[2])], [0, 0, 0]])
    print(f"plant at t = {t} s: A =\n{np.round(lin.A, 4)}")
    print(f"largest |A - analytic A| = {np.abs(lin.A - a_exact).max():.2e}")


def _reference(scenario):
    from wmrctl.core.trajectory import make_reference

    return make_reference(scenario.reference, scenario.simulation.duration)


def main(out: Path, quick: bool = False) -> None:
    scenario = wmrctl.load_scenario()
    plant_check(scenario, params["t_point"])

    dts = params["dts"][::3] if quick else params["dts"]
    fig, ax = plots.subplots(figsize=(7, 4))
    for name in wmrctl.default_controllers():
        rho = [
            spectral_radius(
                sampled_error_map(at_sample_time(scenario, dt), name, t=params["t_point"])
            )
            for dt in dts
        ]
        ax.plot(dts, rho, marker="o", label=plots.label(name), **_line(name))
        print(f"{name}: rho = {np.round(rho, 3)}")
    ax.axhline(1.0, color="0.4", linestyle=":", label="stability limit rho = 1")
    ax.set_xlabel("sample time dt [s]")
    ax.set_ylabel("spectral radius rho [–]")
    ax.set_title(f"Sampled loop linearised about perfect tracking (t = {params['t_point']} s)")
    ax.grid(alpha=0.3)
    ax.legend(loc="upper left")
    out.mkdir(parents=True, exist_ok=True)
    plots.save(fig, out / "linearize_rho.png")
    print(f"figure written to {out}")


def _line(name):
    style = plots.style(name)
    return {k: style[k] for k in ("color", "linestyle") if k in style}


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out/examples"))
    parser.add_argument("--quick", action="store_true", help="fewer sample times")
    args = parser.parse_args()
    main(args.out, args.quick)
