"""Can the calibration's data identify the absorber damping? Its Fisher information from the fitted orders.

The calibration fits log order amplitudes (and the 0.5x-against-1.5x phase) of the engine orders the
two cylinders do not cancel, per speed and sensor, weighted by at least the model floor
(:data:`service.pipeline.calibration.MODEL_FLOOR_LOG`, 3 %; :data:`MODEL_FLOOR_PHASE_RAD`, 3°). This
script takes the same features from the harmonic balance of the time-averaged drivetrain
(:func:`simulator.order_phasors`, the calibration's own model, without its chain correction) of the
``paper`` set at the fit speeds, differentiates them by central differences (±5 % on each
log-parameter of :data:`service.pipeline.calibration.MACHINE_PARAMETERS`), and prints

- per speed, each feature's sensitivity d ln A / d ln c_absorber (a 10 % change of the damping moves
  the amplitude by that times 10 %), against the 3 % floor;
- the Fisher information of ln c_absorber alone, ``sum (J/sigma)^2``, and its Cramér-Rao bound
  ``1/sqrt(I)`` (the sigma if every other parameter were known);
- the marginal bound with every other fitted parameter free, priors included as the calibration
  includes them: ``sqrt([(J^T J / sigma^2 + P)^-1]_aa)``, and the parameters it trades off against
  (the largest correlations).

A bound below 10 % means the data can set the damping to ±10 % at one sigma *if the model were exact*;
the evaluation's misses beyond it are the model's error (the chain correction, imperfections), not
the data's information. Run: ``python scripts/absorber_identifiability.py [--sensor driven-encoder]``
(a few seconds).
"""

from __future__ import annotations

import argparse
import math
import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from service.pipeline.calibration import (
    FITTED_HARMONICS,
    MACHINE_PARAMETERS,
    MODEL_FLOOR_LOG,
    MODEL_FLOOR_PHASE_RAD,
)
from simulator import SENSOR_NODE, DrivetrainModel, load_parameter_set, mean_matrices, order_excitation, order_phasors

KEY = "damping.absorber_damping"
#: Orders a 180° twin does not cancel (half orders and even orders; the calibration's labels).
LABELS = {1: "0.5x", 3: "1.5x", 4: "2x", 5: "2.5x", 7: "3.5x", 8: "4x", 9: "4.5x"}


def features(values: dict[str, float], speeds: list[float], sensor: str) -> tuple[np.ndarray, list[str]]:
    """Log amplitudes of the uncancelled orders above 1 % of 0.5x, and the 0.5x-against-1.5x phase, per speed."""
    base = load_parameter_set(None)
    scale = values.get("pressure.scale", float(base.pressure.scale))
    load = values.get("load.amplitudes", 1.0)
    structural = {k: v for k, v in values.items() if k not in ("pressure.scale", "load.amplitudes")}
    params = base.with_values(structural, "perturbed for the Fisher information") if structural else base
    model = DrivetrainModel(params)
    matrices = mean_matrices(model)
    out: list[float] = []
    names: list[str] = []
    for s in speeds:
        exc = order_excitation(DrivetrainModel(base), s, FITTED_HARMONICS)
        engine, _ = order_phasors(matrices, exc, SENSOR_NODE[sensor], scale=scale, load_factor=load)
        by = dict(zip(exc.harmonics, engine, strict=True))
        a05 = abs(by[1])
        for h in FITTED_HARMONICS:
            if abs(by[h]) >= 0.01 * a05:
                out.append(math.log(abs(by[h])))
                names.append(f"{LABELS[h]}@{s:g}")
        out.append(3.0 * float(np.angle(by[1])) - float(np.angle(by[3])))
        names.append(f"phase@{s:g}")
    return np.asarray(out), names


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sensor", default="driven-encoder", choices=sorted(SENSOR_NODE))
    ap.add_argument("--speeds-hz", default="22,30,38")
    ap.add_argument("--step", type=float, default=0.05, help="central-difference step on each log-parameter")
    args = ap.parse_args()
    speeds = [float(x) for x in args.speeds_hz.split(",")]
    base = load_parameter_set(None)
    keys = [p.key for p in MACHINE_PARAMETERS]
    start = {k: (1.0 if k == "load.amplitudes" else float(base.get(k))) for k in keys}
    f0, names = features(start, speeds, args.sensor)
    sigma = np.array([MODEL_FLOOR_PHASE_RAD if n.startswith("phase") else MODEL_FLOOR_LOG for n in names])
    jac = np.zeros((len(f0), len(keys)))
    for j, k in enumerate(keys):
        up, _ = features({**start, k: start[k] * math.exp(args.step)}, speeds, args.sensor)
        dn, _ = features({**start, k: start[k] * math.exp(-args.step)}, speeds, args.sensor)
        d = up - dn
        is_phase = np.array([n.startswith("phase") for n in names])
        d[is_phase] = (d[is_phase] + math.pi) % (2 * math.pi) - math.pi
        jac[:, j] = d / (2 * args.step)
    a = keys.index(KEY)
    print(f"sensor {args.sensor}, speeds {speeds} Hz, paper set; sensitivity d ln(feature) / d ln({KEY}):")
    for n, v, s in zip(names, jac[:, a], sigma, strict=True):
        if n.startswith("phase"):  # radians per unit log: a 10 % change moves it 0.1 v rad
            print(f"  {n:>12}  {v:+.3f}   (a 10 % damping change turns it {math.degrees(0.1 * abs(v)):.2f} deg,"
                  f" floor {math.degrees(s):.0f} deg)")
        else:
            print(f"  {n:>12}  {v:+.3f}   (a 10 % damping change moves it {abs(v) * 10:.2f} %, floor {s * 100:.0f} %)")
    w = jac / sigma[:, None]
    info_alone = float(w[:, a] @ w[:, a])
    prior = np.diag([0.0 if p.prior_sigma_log is None else 1.0 / p.prior_sigma_log**2 for p in MACHINE_PARAMETERS])
    fisher = w.T @ w + prior
    cov = np.linalg.pinv(fisher)
    sd = np.sqrt(np.diag(cov))
    corr = cov[a] / (sd[a] * sd)
    print(f"Fisher information of ln c_absorber alone: {info_alone:.3g} -> bound {100 / math.sqrt(info_alone):.1f} %")
    print(f"marginal bound, every other parameter free (priors as fitted): {100 * sd[a]:.1f} %")
    order = np.argsort(-np.abs(corr))
    print("largest correlations:", ", ".join([f"{keys[i]} {corr[i]:+.2f}" for i in order if i != a][:4]))


if __name__ == "__main__":
    main()
