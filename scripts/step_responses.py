"""Step responses of the autopilot on the default vehicle: docs/figures/step_*.png.

    python scripts/step_responses.py [--out docs/figures]

step_heading.png  heading steps of 30, 90 and 178 degrees (hold depth, speed 0)
step_depth.png    depth steps of 1, 5 and 20 m
step_speed.png    surge speed steps to 0.2, 0.6 and 0.9 m/s
step_los.png      LOS onto a straight line from 10 m off, in still water and in a 0.2 m/s
                  cross current, plain LOS (sigma = 0) and integral LOS (the default)

Each response panel marks the 5 % band and prints the overshoot and 5 % settling time;
the lower panel shows the generalised force the loop asked for.
"""

from __future__ import annotations

import argparse
import math
from collections.abc import Callable
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import numpy as np

from auvplan.control.autopilot import Autopilot
from auvplan.control.loop import Trace, run_closed_loop
from auvplan.control.los import LosGuidance, PathStatus
from auvplan.control.spec import ControllersSpec, LosSpec
from auvplan.dynamics import Nav, VehicleModel


def metrics(t: np.ndarray, y: np.ndarray, target: float, start: float) -> tuple[float, float]:
    """(overshoot as a fraction of the step, 5 % settling time [s])."""
    step = target - start
    overshoot = max(0.0, float(np.max((y - target) * np.sign(step)))) / abs(step)
    outside = np.nonzero(np.abs(y - target) > 0.05 * abs(step))[0]
    settle = float(t[min(outside[-1] + 1, len(t) - 1)]) if len(outside) else 0.0
    return overshoot, settle


def _run(
    law_of: Callable[[Autopilot], Callable[[Nav], np.ndarray]],
    seconds: float,
    pose=(0.0, 0.0, 10.0, 0.0),
    current=(0.0, 0.0, 0.0),
    controllers: ControllersSpec | None = None,
) -> tuple[Trace, list[tuple[float, ...]]]:
    ap = Autopilot(controllers=controllers)
    law = law_of(ap)
    taus: list[tuple[float, ...]] = []

    def logged(n: Nav) -> np.ndarray:
        out = law(n)
        taus.append(ap.tau)
        return out

    trace = run_closed_loop(VehicleModel(pose=pose), logged, seconds, 0.1, current)
    assert trace is not None
    return trace, taus


def step_figure(
    path: Path,
    title: str,
    unit: str,
    index: int,
    steps: list[float],
    start: float,
    law: Callable[[float], Callable[[Autopilot], Callable]],
    seconds: float,
    tau_index: int,
    tau_unit: str,
    scale: float = 1.0,
) -> None:
    fig, (ax, axf) = plt.subplots(
        2, 1, figsize=(8, 6), sharex=True, gridspec_kw={"height_ratios": [3, 1.4]}
    )
    for k, target in enumerate(steps):
        tr, taus = _run(law(target), seconds)
        y = tr.nav[:, index]
        if index == 3:
            y = np.unwrap(y)
        o, ts = metrics(tr.t, y, target, start)
        color = f"C{k}"
        short = unit.split(" ")[-1].strip("[]")
        ax.plot(
            tr.t,
            y * scale,
            color=color,
            label=f"to {target * scale:g} {short}: overshoot {100 * o:.1f} %, "
            f"settles (5 %) in {ts:.1f} s",
        )
        ax.axhline(target * scale, color=color, lw=0.6, ls=":")
        band = 0.05 * abs(target - start)
        ax.axhspan((target - band) * scale, (target + band) * scale, color=color, alpha=0.08)
        axf.plot(tr.t[:-1], [t[tau_index] for t in taus], color=color)
    ax.set_ylabel(unit)
    ax.set_title(title)
    ax.legend(loc="lower right", fontsize=8)
    ax.grid(alpha=0.3)
    axf.set_ylabel(tau_unit)
    axf.set_xlabel("time [s]")
    axf.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def los_figure(path: Path) -> None:
    fig, (ax, axe) = plt.subplots(2, 1, figsize=(8, 7), gridspec_kw={"height_ratios": [2, 1.4]})
    cases = [
        ("still water, ILOS", 0.4, 0.0),
        ("0.2 m/s cross current, plain LOS", 0.0, 0.2),
        ("0.2 m/s cross current, ILOS (default)", 0.4, 0.2),
    ]
    for k, (name, sigma, cur) in enumerate(cases):
        spec = ControllersSpec(los=LosSpec(integral_gain=sigma))
        g = LosGuidance([(0.0, 0.0), (160.0, 0.0)], spec.los)
        log: list[PathStatus] = []

        def law_of(ap: Autopilot, g: LosGuidance = g, log: list[PathStatus] = log):
            def law(n: Nav) -> np.ndarray:
                thrust, st = ap.follow(n, g)
                log.append(st)
                return thrust

            return law

        tr, _ = _run(
            law_of, 250.0, pose=(0.0, 10.0, 10.0, 0.0), current=(0.0, cur, 0.0), controllers=spec
        )
        e = np.array([s.cross_track_m for s in log])
        ax.plot(tr.nav[:, 0], tr.nav[:, 1], color=f"C{k}", label=name)
        axe.plot(tr.t[:-1], e, color=f"C{k}", label=f"{name}: e(end) = {e[-1]:+.3f} m")
    ax.plot([0, 160], [0, 0], "k--", lw=1, label="path")
    ax.set_xlabel("x (east) [m]")
    ax.set_ylabel("y (north) [m]")
    ax.set_title("LOS path following (lookahead 3 m) from 10 m off the line")
    ax.legend(fontsize=8)
    ax.grid(alpha=0.3)
    axe.axhline(0.0, color="k", lw=0.6)
    axe.set_xlabel("time [s]")
    axe.set_ylabel("cross-track error e [m]")
    axe.set_ylim(-2.0, 10.5)
    axe.legend(fontsize=8)
    axe.grid(alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--out", default="docs/figures")
    args = ap.parse_args(argv)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    step_figure(
        out / "step_heading.png",
        "Heading steps (PID on yaw, depth held at 10 m)",
        "heading [deg]",
        3,
        [math.radians(d) for d in (30.0, 90.0, 178.0)],
        0.0,
        lambda tg: lambda a: lambda n: a.heading_depth_speed(n, tg, 10.0, 0.0),
        20.0,
        3,
        "N [N m]",
        scale=180.0 / math.pi,
    )
    step_figure(
        out / "step_depth.png",
        "Depth steps from 10 m (PID on z, z down)",
        "depth [m]",
        2,
        [11.0, 15.0, 30.0],
        10.0,
        lambda tg: lambda a: lambda n: a.heading_depth_speed(n, 0.0, tg, 0.0),
        50.0,
        2,
        "Z [N]",
    )
    step_figure(
        out / "step_speed.png",
        "Surge speed steps (PI + damping feedforward)",
        "u [m/s]",
        4,
        [0.2, 0.6, 0.9],
        0.0,
        lambda tg: lambda a: lambda n: a.heading_depth_speed(n, 0.0, 10.0, tg),
        10.0,
        0,
        "X [N]",
    )
    los_figure(out / "step_los.png")
    for name in ("step_heading", "step_depth", "step_speed", "step_los"):
        print(out / f"{name}.png")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
