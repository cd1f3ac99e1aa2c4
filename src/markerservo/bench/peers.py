"""``bench peers``: our IBVS law on the canonical scenarios of ViSP and of Corke's RVC3
(free-flying camera, the peers' own inputs; ``markerservo.control.ibvs_scenarios``).

ViSP ``tutorial-ibvs-4pts`` documents 191 iterations with λ = 0.5 and 91 with
vpAdaptiveGain(4, 0.4, 30); RVC3's IBVS example 85 steps with exact depth, 108 with a fixed
depth of 1 m and 71 with 10 m. The scenarios are deterministic, so --quick runs them all.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from markerservo.bench.results import SuiteOutput, Table, new_figure, save_figure
from markerservo.control.ibvs_scenarios import (
    RVC3_REFERENCE_STEPS,
    IbvsScenarioResult,
    rvc3_ibvs,
    visp_ibvs_4pts,
)


def run(quick: bool, out: Path) -> SuiteOutput:
    del quick  # a few ms each
    const, adapt = visp_ibvs_4pts(adaptive=False), visp_ibvs_4pts(adaptive=True)
    rvc = {k: rvc3_ibvs("exact" if k == "exact" else float(k)) for k in ("exact", "1.0", "10.0")}
    data = {
        "visp_ibvs_4pts": {
            "iterations_constant_gain": const.iterations,
            "iterations_adaptive_gain": adapt.iterations,
            "final_error": const.final_error,
            "final_error_adaptive": adapt.final_error,
            "reference_constant_gain": 191,
            "reference_adaptive_gain": 91,
            "converged": const.converged and adapt.converged,
        },
        "rvc3_ibvs": {
            "steps_exact_depth": rvc["exact"].iterations,
            "steps_depth_1": rvc["1.0"].iterations,
            "steps_depth_10": rvc["10.0"].iterations,
            "reference": {
                "steps_exact_depth": RVC3_REFERENCE_STEPS["exact"],
                "steps_depth_1": RVC3_REFERENCE_STEPS["1.0"],
                "steps_depth_10": RVC3_REFERENCE_STEPS["10.0"],
            },
            "final_error_px": {k: r.final_error for k, r in rvc.items()},
        },
    }
    t = Table("peers: our IBVS law on the peers' canonical scenarios",
              ["scenario", "ours", "peer documents", "final error"])  # fmt: skip
    t.add("ViSP tutorial-ibvs-4pts, λ = 0.5", const.iterations, 191, const.final_error)
    t.add("ViSP tutorial-ibvs-4pts, adaptive (4, 0.4, 30)", adapt.iterations, 91,
          adapt.final_error)  # fmt: skip
    for k, label in (("exact", "exact depth"), ("1.0", "fixed depth 1 m"),
                     ("10.0", "fixed depth 10 m")):  # fmt: skip
        t.add(f"RVC3 IBVS, {label}", rvc[k].iterations, RVC3_REFERENCE_STEPS[k],
              rvc[k].final_error)  # fmt: skip
    return SuiteOutput(data, [t], [_plot(const, adapt, rvc, out)])


def _plot(
    const: IbvsScenarioResult,
    adapt: IbvsScenarioResult,
    rvc: dict[str, IbvsScenarioResult],
    out: Path,
) -> str:
    fig, axes = new_figure(2, 1, (10.0, 3.6))
    ax = axes[0, 0]
    ax.semilogy(const.error_history, label=f"λ = 0.5: {const.iterations} it (ViSP 191)")
    ax.semilogy(adapt.error_history, label=f"adaptive: {adapt.iterations} it (ViSP 91)")
    ax.axhline(1e-4, color="k", ls="--", lw=1)
    ax.set_xlabel("iteration")
    ax.set_ylabel("‖s − s*‖² (normalised)")
    ax.set_title("ViSP tutorial-ibvs-4pts")
    ax.legend(fontsize=8)
    ax = axes[0, 1]
    for k, r in rvc.items():
        ref = RVC3_REFERENCE_STEPS[k]
        ax.semilogy(np.arange(1, len(r.error_history) + 1), r.error_history,
                    label=f"depth {k}: {r.iterations} steps (RVC3 {ref})")  # fmt: skip
    ax.axhline(0.5, color="k", ls="--", lw=1)
    ax.set_xlabel("step")
    ax.set_ylabel("‖e‖ (px)")
    ax.set_title("RVC3 IBVS example")
    ax.legend(fontsize=8)
    return save_figure(fig, out, "peers.png")
