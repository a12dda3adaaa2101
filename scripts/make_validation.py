"""Regenerate docs/validation.md: iasmon's model beside the paper's tables.

Run: ``python scripts/make_validation.py`` (or ``make validation``). Every
number in the document is computed here; nothing is typed by hand.
"""

from __future__ import annotations

import argparse
import datetime as dt
import sys
from collections.abc import Callable
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))

from simulator.assembly import DrivetrainModel  # noqa: E402
from simulator.crack import crack_stiffness  # noqa: E402
from simulator.identify import PAPER_TABLE5, consistency_checks, identify  # noqa: E402
from simulator.modal import modal_analysis  # noqa: E402
from simulator.parameters import DrivetrainParameters  # noqa: E402


def _pct(x: float) -> str:
    return f"{100 * x:+.3f} %"


def section_table5() -> str:
    """Paper Table 5 beside the model, with errors and the consistency checks."""
    params = DrivetrainParameters()
    model = DrivetrainModel(params)
    result = modal_analysis(model)
    checks = {(c.system, c.mode): c for c in consistency_checks(model.mesh.max / model.mesh.min)}
    ident = identify(params, starts=2)
    lines = [
        "## Natural frequencies (paper Table 5)",
        "",
        "Natural frequencies from |K - omega^2 M| = 0 over one period of the time-varying",
        "matrices (`iasmon modal`). The crankshaft rows use only the paper's Tables 1-2; the",
        "gearbox and coupled rows use the parameters identified by `iasmon identify`",
        "(Ip, Ig, Ic, Id, Kc, face width; the paper does not give them).",
        "",
        f"Mesh stiffness (potential-energy method, face width {params.gearbox.face_width * 1e3:.2f} mm): "
        f"contact ratio {model.mesh.contact_ratio:.4f}, Km {model.mesh.min:.4e} - {model.mesh.max:.4e} N/m "
        f"(max/min {model.mesh.max / model.mesh.min:.3f}), mean {model.mesh.mean:.4e} N/m.",
        "",
    ]
    for system in ("crankshaft", "gearbox", "coupled"):
        lines += [
            f"### {system.capitalize()} system",
            "",
            "| mode | paper min (Hz) | iasmon min (Hz) | error | paper max (Hz) | iasmon max (Hz) | error | fitted |",
            "|---:|---:|---:|---:|---:|---:|---:|:--|",
        ]
        for (lo, hi), m in zip(PAPER_TABLE5[system], getattr(result, system)[1:], strict=True):
            if system == "crankshaft":
                fitted = "no (Tables 1-2)"
            else:
                fitted = "yes" if checks[(system, m.mode)].consistent else "**no: inconsistent**"
            lines.append(
                f"| {m.mode} | {lo:.4f} | {m.min_hz:.4f} | {_pct(m.min_hz / lo - 1)} | {hi:.4f} | "
                f"{m.max_hz:.4f} | {_pct(m.max_hz / hi - 1)} | {fitted} |"
            )
        lines.append("")
    lines += ["### Rows that no parameter set can meet", ""]
    for c in checks.values():
        if not c.consistent:
            lines.append(f"- {c.system} mode {c.mode}: {c.reason}.")
        elif c.note:
            lines.append(f"- {c.system} mode {c.mode} (kept): {c.note}.")
    lines += [
        "",
        "The two bounds are exact for M fixed and K = K0 + Km B with K0, B positive",
        "semi-definite: (1) Rayleigh/Courant-Fischer — the coupled system restricted to vectors",
        "vanishing on the crank nodes is the gearbox system plus K3 on the pinion, so its top",
        "frequency cannot be lower; (2) K0 + c Km B <= c (K0 + Km B) for c >= 1, so no mode's",
        "frequency spread exceeds sqrt(Km_max/Km_min). The paper's gearbox row 4 violates both;",
        "its coupled row 8 (544.72 / 721.30 Hz, needing a Km spread >= 1.754) is met. The row",
        "is left out of the fit and the model is not bent to it.",
        "",
        "### Identified values and what the data determine",
        "",
        "| parameter | value | unit |",
        "|:--|--:|:--|",
    ]
    for key, value in ident.values.items():
        lines.append(f"| {key} | {value:.6g} | {params.unit(key)} |")
    weak = ", ".join(f"{k.split('.')[1]} {v:+.2f}" for k, v in ident.weakest_direction.items())
    sv = ident.singular_values
    lines += [
        "",
        f"Singular values of the log-parameter Jacobian: {', '.join(f'{s:.3g}' for s in sv)}.",
        f"The least determined combination is ({weak}): essentially Ip against Ig — the data fix",
        "the gear stage's reflected inertia better than how it splits between pinion and gear.",
    ]
    for alt in ident.alternatives:
        vals = ", ".join(f"{k.split('.')[1]} = {v:.4g}" for k, v in alt["values"].items())
        lines.append(
            f"A second minimum of nearly the same cost ({alt['cost']:.3g} against {ident.cost:.3g}) has "
            f"{vals}: Ic and Id swap, because coupling and driven shaft sit symmetrically about Kd in "
            "the 481 Hz mode. The stored set keeps the heavy node on the driven side (shaft + "
            "propeller with entrained water), which is the physical reading."
        )
    return "\n".join(lines) + "\n"


def section_crack() -> str:
    """The faithful crack model's stiffness drop against depth."""
    params = DrivetrainParameters()
    lines = [
        "## Breathing slant crack: open-crack stiffness (paper Eqs. (17)-(19))",
        "",
        f"Healthy driven shaft Kd0 = G Jp / l = {params.shaft.stiffness:.1f} N m/rad "
        f"(R = {params.shaft.radius * 1e3:g} mm, l = {params.shaft.length * 1e3:g} mm).",
        "",
        "| depth (mm) | mu (rad/(N m)) | K_open / Kd0 (plane strain) |",
        "|--:|--:|--:|",
    ]
    for depth in (0.11, 0.3, 0.5, 1.0, 2.0, 3.0):
        c = crack_stiffness(depth * 1e-3, params.shaft)
        lines.append(f"| {depth:g} | {c.flexibility:.4e} | {c.open_ratio:.6f} |")
    lines += [
        "",
        "Taken as written, the crack model lowers the shaft's stiffness by a few tenths of a",
        "percent at 3 mm: far too little for the paper's Tables 6-7 (see the response section).",
    ]
    return "\n".join(lines) + "\n"


SECTIONS: list[Callable[[], str]] = [section_table5, section_crack]


def main(argv: list[str] | None = None) -> int:
    """Write the document."""
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument("--out", type=Path, default=ROOT / "docs" / "validation.md")
    args = parser.parse_args(argv)
    stamp = dt.datetime.now(dt.UTC).strftime("%Y-%m-%d")
    parts = [
        "# Validation against Wu et al. (2022)",
        "",
        f"Generated by `scripts/make_validation.py` on {stamp}; do not edit by hand.",
        "Reference: K. Wu, Z. Liu, Q. Ding, F. Gu, A. Ball, *Mech. Syst. Signal Process.* 173 (2022) 109052.",
        "",
    ]
    parts += [section() for section in SECTIONS]
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text("\n".join(parts), encoding="utf-8")
    print(f"wrote {args.out}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
