"""TECS LQG (issue 23): the sampled LQR on the reel tensions and end-platform thrusters fed by a Kalman
filter that reads only reel tensions, reel lengths and relative GPS of the platforms, from 0.02 rad
librations, beside the full-state sampled LQR and the passive system (reels locked), 2 orbits.

Run: python examples/tecs_lqg.py [--out out/] [--orbits 2] [--seed 0] [--process-noise-scale 0.1]
Prints the design (filter sigmas, the sensor set's observability), each run's libration residual over
the second orbit (rms and max), the estimation error after one orbit and the wall times; writes
tecs_lqg_estimates.png (true vs estimated librations), tecs_lqg_error.png (estimation error) and
tecs_lqg_librations.png (the three runs).

Plant: presets.tecs_reeled() with the paper's 1.2 % structural damping, every libration angle
theta_j, phi_j (j = 1..3) at 0.02 rad, the rest at the stationkeeping equilibrium; rtol = atol = 1e-7.

Sensors (all every SAMPLE_TIME = 1 s, no latency, no bias; noise as standard deviation of each
reading, drawn from ``--seed``):

* the load cell at each reel, tension_j_lower: 0.1 N;
* the reel encoders, reel_length_j: 1 mm;
* relative GPS of the two end platforms (bodies 1 and 4) and of the station (body 2),
  position_i_x|y|z: 5 cm.

The station's GPS is there because the issue's set (end platforms only) is not detectable: it does
not see tether 2's out-of-plane transverse mode (observability 1.1e-10, ``tc.observability``), which
is neutrally stable (Re lambda / Omega = -6.8e-14 even with the 1.2 % damping), so no Kalman filter
exists and ``with_estimator`` refuses it (printed below). The station is a platform (TECS's bodies:
lower platform, station, elevator, upper platform); its z reading raises that mode's observability to
2e-7 and makes the set detectable.

Controller: ``tc.controllers.lqr(..., sample_time=1 s)`` (a discrete design) on tension_1..3 and
thrust_1_x|y|z, thrust_4_x|y|z, with the tension weights raised to 100 1/N^2 (default 0.01): the default
weights put a 48.8 1/s reel pole, which a 1 s hold cannot follow; with 100 the continuous design's
fastest pole is 5.55 1/s. Bounds: tensions in [1, 2000] N, thrust +-20 N (``cases.circular.TECS_LIMITS``).
The filter: ``with_estimator`` (the steady-state discrete Kalman filter) with PROCESS_NOISE_SCALE =
0.1 times the default process noise (``estimation.default_process_noise``: 0.01 rad at the orbital
rate, a generic intensity). The simulated plant has no process disturbance; the filter's process
noise only has to cover the nonlinearity at 0.02 rad, and over five seeds 0.1 is the knee of the
trade: the largest estimation error after one orbit falls from 7.2e-4..1.04e-3 rad (the default)
and 5.1e-4..7.4e-4 (0.3) to 3.6e-4..5.0e-4 rad with the residual unchanged (1.04x-1.09x the
LQR's), while 0.03 lowers the error to 2.4e-4..3.2e-4 but raises the residual to 1.14x-1.22x
(docs/validation.md).
Not the EKF: at 0.02 rad the linear model holds (the estimation error below shows it), and
``with_ekf`` integrates the nonlinear flow and its sensitivity over every hold beside the plant's,
a cost per sample that the 11,230 s run does not need.

Measured (seed 0; docs/validation.md, "TECS LQG through reel tensions, reel lengths and platform
GPS"): over the second orbit the output feedback's residual is 1.03x the full-state LQR's in rms
(goal <= 1.5x, met); the largest libration estimation error after one orbit is 5.0e-4 rad (phi_2,
goal < 1e-3, met; seeds 1-4: 3.6e-4 to 4.7e-4; at the default process noise, --process-noise-scale 1,
1.04e-3).
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import time
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np

import tethercontrol as tc
from tethercontrol.analysis import plotting
from tethercontrol.cases.circular import END_THRUSTERS, TECS_LIMITS, TENSIONS
from tethercontrol.controllers.estimation import default_process_noise
from tethercontrol.errors import InputError
from tethercontrol.system.variants import passive_system

SAMPLE_TIME = 1.0  # s
TENSION_NOISE = 0.1  # N
ENCODER_NOISE = 1e-3  # m
GPS_NOISE = 0.05  # m
TENSION_WEIGHT = 100.0  # 1/N^2, on each reel tension input
DAMPING = 0.012
START = 0.02  # rad, every libration angle
TOLERANCE = 1e-7
PROCESS_NOISE_SCALE = 0.1  # the filter's process noise over the default (module docstring)
ANGLES = [f"{kind}_{j}" for j in (1, 2, 3) for kind in ("theta", "phi")]
INPUTS = TENSIONS + END_THRUSTERS
END_GPS = [f"position_{i}_{axis}" for i in (1, 4) for axis in "xyz"]
STATION_GPS = [f"position_2_{axis}" for axis in "xyz"]


def system() -> tc.TetheredSystem:
    """The damped reeled TECS at its equilibrium (the librations are set by :data:`INITIAL`)."""
    return dataclasses.replace(tc.presets.tecs_reeled(initial=None), structural_damping_ratio=DAMPING)


INITIAL = dict.fromkeys(ANGLES, START)


def sensors(station: bool = True) -> list[tc.Sensor]:
    """The sensor set (module docstring); ``station=False``: the issue's set, end platforms only."""
    names = [(f"tension_{j}_lower", TENSION_NOISE) for j in (1, 2, 3)] + [(f"reel_length_{j}", ENCODER_NOISE) for j in (1, 2, 3)]
    names += [(name, GPS_NOISE) for name in END_GPS + (STATION_GPS if station else [])]
    return [tc.Sensor(name, noise=noise, sample_period=SAMPLE_TIME) for name, noise in names]


def design(lin: tc.LinearModel, process_noise_scale: float = PROCESS_NOISE_SCALE):
    """(the full-state sampled LQR, the same LQR behind the Kalman filter of :func:`sensors`, its
    process noise ``process_noise_scale`` times the default, ``estimation.default_process_noise``)."""
    feedback = tc.controllers.lqr(
        lin, INPUTS, weights=dict.fromkeys(TENSIONS, TENSION_WEIGHT), limits=TECS_LIMITS, sample_time=SAMPLE_TIME
    )
    noise = {name: process_noise_scale * value for name, value in default_process_noise(lin).items()}
    return feedback, tc.controllers.with_estimator(feedback, lin, sensors(), noise=noise)


def run(
    duration: float,
    seed: int = 0,
    outputs_every: float = 10.0,
    passive: bool = True,
    full_state: bool = True,
    process_noise_scale: float = PROCESS_NOISE_SCALE,
) -> dict:
    """The three runs over ``duration`` [s]: {"passive", "LQR (full state)", "LQG (output feedback)"}
    -> (SimulationResult, wall time [s]) (``passive``, ``full_state``: whether to run those), and
    "controllers" -> (feedback, estimated)."""
    plant = system()
    model = tc.Model(plant)
    lin = tc.linearize(model)
    feedback, estimated = design(lin, process_noise_scale)
    times = np.arange(0.0, duration + 0.5 * outputs_every, outputs_every)
    times = times[times <= duration]
    runs = {}
    cases = [("LQR (full state)", model, feedback)] if full_state else []
    cases.append(("LQG (output feedback)", model, estimated))
    if passive:
        cases.insert(0, ("passive", tc.Model(passive_system(plant)), None))
    for label, which, controller in cases:
        clock = time.perf_counter()
        result = tc.simulate(
            which,
            duration,
            INITIAL,
            controller=controller,
            t_eval=times,
            rtol=TOLERANCE,
            atol=TOLERANCE,
            progress=False,
            seed=seed,
        )
        runs[label] = (result, time.perf_counter() - clock)
        if result.status != "completed":
            raise RuntimeError(f"{label}: {result.status}: {result.message}")
    runs["controllers"] = (feedback, estimated)
    return runs


def residual(result, start: float) -> tuple[float, float]:
    """(rms over the six angles and the samples t >= start, max |angle| there) [rad]."""
    kept = result.t >= start
    values = np.array([result[name][kept] for name in ANGLES])
    return float(np.sqrt(np.mean(values**2))), float(np.abs(values).max())


def estimation_error(result, start: float) -> float:
    """max |estimation error| of the six angles over t >= start [rad]."""
    kept = result.t >= start
    return float(max(np.abs(result[f"estimation_error_{name}"][kept]).max() for name in ANGLES))


def angle_panels(curves: dict, title: str):
    """The six librations, one panel each: ``curves`` maps a label to (result, column pattern, line style)."""
    fig, axes = plt.subplots(3, 2, figsize=(10, 7), sharex=True)
    for ax, name in zip(axes.ravel(), ANGLES, strict=True):
        for label, (result, column, style) in curves.items():
            ax.plot(result.t, result[column.format(name)], style, lw=0.9, label=label)
        ax.set_ylabel(f"{name} [rad]")
        ax.grid(alpha=0.3)
    axes[0, 0].legend(fontsize=7)
    for ax in axes[-1]:
        ax.set_xlabel("t [s]")
    fig.suptitle(title)
    fig.tight_layout()
    return fig


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", type=Path, default=Path("out"))
    parser.add_argument("--orbits", type=float, default=2.0)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument(
        "--process-noise-scale",
        type=float,
        default=PROCESS_NOISE_SCALE,
        help=f"the filter's process noise over the default (default {PROCESS_NOISE_SCALE:g})",
    )
    args = parser.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    plant = system()
    orbit = 2.0 * math.pi / plant.orbit.mean_motion
    lin = tc.linearize(tc.Model(plant))
    print(
        f"sensors every {SAMPLE_TIME:g} s: tension {TENSION_NOISE:g} N, reel length {ENCODER_NOISE * 1e3:g} mm, GPS {GPS_NOISE * 1e2:g} cm"
    )
    try:
        tc.controllers.with_estimator(design(lin)[0], lin, sensors(station=False))
        print("end-platform GPS only: accepted")
    except InputError as error:
        print(f"end-platform GPS only (the issue's set): refused: {error}")
    for label, names in (
        ("end platforms only", [s.name for s in sensors(False)]),
        ("with the station", [s.name for s in sensors()]),
    ):
        worst = min(tc.observability(lin, names), key=lambda o: o.observability)
        print(
            f"  least observable mode, {label}: mode {worst.mode.index} ({worst.mode.kind}, tether {worst.mode.tether}) {worst.observability:.3g}"
        )
    runs = run(args.orbits * orbit, seed=args.seed, process_noise_scale=args.process_noise_scale)
    feedback, estimated = runs.pop("controllers")
    filt = estimated.design
    n = filt.A_d.shape[0]
    sigma = dict(zip(filt.lin.state_names, np.sqrt(np.diag(filt.P)[:n]), strict=True))
    print("filter a-priori sigma [rad]: " + ", ".join(f"{name} {sigma[name]:.2e}" for name in ANGLES))
    print(f"filter error spectral radius per sample {np.abs(np.linalg.eigvals(filt.error_matrix())).max():.10f}")
    start = (args.orbits - 1.0) * orbit if args.orbits > 1.0 else 0.0
    print(f"\nlibration residual over t >= {start:.0f} s (six angles) [rad], wall time [s] (seed {args.seed}):")
    figures = {}
    for label, (result, wall) in runs.items():
        rms, peak = residual(result, start)
        figures[label] = (rms, peak)
        print(f"  {label:22s} rms {rms:.3e}  max {peak:.3e}  ({wall:.1f} s)")
    lqr_rms, lqr_max = figures["LQR (full state)"]
    lqg_rms, lqg_max = figures["LQG (output feedback)"]
    print(f"  output feedback / full state: rms {lqg_rms / lqr_rms:.3f}, max {lqg_max / lqr_max:.3f} (goal <= 1.5)")
    measured = runs["LQG (output feedback)"][0]
    after = min(orbit, 0.5 * args.orbits * orbit)  # one orbit (half the run when shorter)
    print(f"max |libration estimation error| after {after:.0f} s: {estimation_error(measured, after):.3e} rad (goal < 1e-3)")
    for name in ANGLES:
        kept = measured.t >= after
        print(f"  {name}: {np.abs(measured[f'estimation_error_{name}'][kept]).max():.3e}")

    curves = {"true": (measured, "{}", "-"), "estimated": (measured, "estimate_{}", "--")}
    plotting.save(angle_panels(curves, "TECS LQG: true vs estimated librations"), args.out / "tecs_lqg_estimates.png")

    fig, ax = plt.subplots(figsize=(8, 3.5))
    for name in ANGLES:
        ax.semilogy(measured.t, np.abs(measured[f"estimation_error_{name}"]), lw=0.7, label=name)
    ax.axhline(1e-3, color="k", ls="--", lw=0.8)
    ax.axvline(orbit, color="gray", ls=":", lw=0.8)
    ax.set_xlabel("t [s]")
    ax.set_ylabel("|estimation error| [rad]")
    ax.legend(fontsize=7, ncol=3)
    ax.grid(alpha=0.3)
    fig.suptitle("TECS LQG: libration estimation error (1e-3 rad dashed, one orbit dotted)")
    fig.tight_layout()
    plotting.save(fig, args.out / "tecs_lqg_error.png")

    curves = {label: (result, "{}", "-") for label, (result, _) in runs.items()}
    plotting.save(
        angle_panels(curves, "TECS from 0.02 rad: passive vs full-state LQR vs LQG"), args.out / "tecs_lqg_librations.png"
    )
    print(f"wrote {args.out}/tecs_lqg_estimates.png, tecs_lqg_error.png, tecs_lqg_librations.png")


if __name__ == "__main__":
    main()
