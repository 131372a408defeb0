"""The paper's figures from experiment rows (matplotlib, Agg backend, PNG files).

An *instance* is one (n_tasks, n_agents) pair, the paper's "problem instance 1-3";
each function draws one subplot per instance. Rows and summaries are those of
:mod:`train.stats` for one planner and one planner latency (except the sweep).
"""

from __future__ import annotations

from collections.abc import Iterable, Sequence
from pathlib import Path

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402

from train.stats import Row  # noqa: E402

_COLOURS = plt.rcParams["axes.prop_cycle"].by_key()["color"]


def _instances(rows: Iterable[Row]) -> list[tuple[int, int]]:
    return sorted({(int(r["n_tasks"]), int(r["n_agents"])) for r in rows})


def _label(instance: tuple[int, int]) -> str:
    return f"{instance[0]} tasks, {instance[1]} robots"


def _axes(n: int, rows: int = 1, **kw):
    fig, axes = plt.subplots(rows, n, squeeze=False, figsize=(4.2 * n, 3.4 * rows), **kw)
    return fig, axes


def _save(fig, path: Path, title: str) -> Path:
    fig.suptitle(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return Path(path)


def fig4_mean_makespan(summary: Sequence[Row], approaches: Sequence[str], path: Path) -> Path:
    """Fig. 4: mean makespan (± one standard deviation) per failure count, one bar per approach."""
    instances = _instances(summary)
    fig, axes = _axes(len(instances), sharey=False)
    width = 0.8 / max(len(approaches), 1)
    for ax, inst in zip(axes[0], instances):
        mine = [s for s in summary if (s["n_tasks"], s["n_agents"]) == inst]
        failures = sorted({int(s["failures"]) for s in mine})
        for i, approach in enumerate(approaches):
            by_f = {int(s["failures"]): s for s in mine if s["approach"] == approach}
            x = np.array([f for f in failures if f in by_f], dtype=float)
            ax.bar(x + (i - (len(approaches) - 1) / 2) * width,
                   [by_f[f]["makespan_mean"] for f in x.astype(int)], width,
                   yerr=[by_f[f]["makespan_std"] for f in x.astype(int)], capsize=2,
                   color=_COLOURS[i % len(_COLOURS)], label=approach)
        ax.set_xticks(failures)
        ax.set_xlabel("robot failures")
        ax.set_ylabel("mean makespan [s]")
        ax.set_title(_label(inst))
    axes[0][0].legend(fontsize="small")
    return _save(fig, path, "Mean makespan per approach (error bars: \u00b11 standard deviation)")


def fig5_distributions(rows: Sequence[Row], approaches: Sequence[str], path: Path) -> Path:
    """Fig. 5: makespan histograms per instance (rows) and failure count >= 1 (columns); dashed: medians."""
    instances = _instances(rows)
    failures = sorted({int(r["failures"]) for r in rows if int(r["failures"]) >= 1}) or [0]
    fig, axes = _axes(len(failures), rows=len(instances))
    for i, inst in enumerate(instances):
        for j, f in enumerate(failures):
            ax = axes[i][j]
            cell = [r for r in rows if (r["n_tasks"], r["n_agents"]) == inst and int(r["failures"]) == f]
            values = {a: np.array([r["makespan_s"] for r in cell if r["approach"] == a]) for a in approaches}
            pooled = np.concatenate([v for v in values.values() if v.size] or [np.zeros(1)])
            bins = np.histogram_bin_edges(pooled, bins=min(15, max(4, pooled.size // 4)))
            for k, (approach, v) in enumerate(values.items()):
                if not v.size:
                    continue
                colour = _COLOURS[k % len(_COLOURS)]
                ax.hist(v, bins=bins, histtype="step", linewidth=1.5, color=colour, label=approach)
                ax.axvline(float(np.median(v)), color=colour, linestyle="--", linewidth=1.2)
            ax.set_title(f"{_label(inst)}, {f} failure{'s' if f != 1 else ''}", fontsize="medium")
            ax.set_xlabel("makespan [s]")
            ax.set_ylabel("missions")
    axes[0][0].legend(fontsize="small")
    return _save(fig, path, "Makespan distributions (dashed: medians)")


def fig6_replans(rows: Sequence[Row], approach: str, path: Path) -> Path:
    """Fig. 6: cumulative re-plans by the agents (solid) and the planner (dashed) over the repetitions.

    Per instance and failure count >= 1, normalised by the cell's total number of re-plans
    (``failures x repetitions`` when every failure was handled): the curves end at the
    shares of failures repaired locally and by the planner.
    """
    mine = [r for r in rows if r["approach"] == approach]
    instances = _instances(mine) or [(0, 0)]
    fig, axes = _axes(len(instances), sharey=True)
    for ax, inst in zip(axes[0], instances):
        cell_rows = [r for r in mine if (r["n_tasks"], r["n_agents"]) == inst]
        for k, f in enumerate(sorted({int(r["failures"]) for r in cell_rows if int(r["failures"]) >= 1})):
            cell = sorted((r for r in cell_rows if int(r["failures"]) == f), key=lambda r: r["rep"])
            agents = np.cumsum([r["local_repairs"] for r in cell], dtype=float)
            planner = np.cumsum([r["planner_calls"] for r in cell], dtype=float)
            total = max(agents[-1] + planner[-1], 1.0)
            runs = np.arange(1, len(cell) + 1)
            colour = _COLOURS[k % len(_COLOURS)]
            ax.plot(runs, agents / total, color=colour, label=f"f={f}: agents")
            ax.plot(runs, planner / total, color=colour, linestyle="--", label=f"f={f}: planner")
        ax.set_xlabel("run")
        ax.set_ylabel("normalised cumulative re-plans")
        ax.set_ylim(0, 1.02)
        ax.set_title(_label(inst))
        ax.legend(fontsize="x-small")
    return _save(fig, path, f"Re-plans by agents vs planner ({approach})")


def latency_sweep(comparison: Sequence[Row], path: Path) -> Path:
    """Makespan difference (reference - approach, paired mean; band: quartiles) vs planner latency.

    Above zero the approach (GLocal) is shorter; where a curve crosses zero it stops
    paying off. One subplot per instance, one curve per planner, approach and failure count >= 1.
    """
    rows = [c for c in comparison if int(c["failures"]) >= 1]
    instances = _instances(rows) or [(0, 0)]
    fig, axes = _axes(len(instances))
    for ax, inst in zip(axes[0], instances):
        mine = [c for c in rows if (c["n_tasks"], c["n_agents"]) == inst]
        curves = sorted({(c["planner"], c["approach"], int(c["failures"])) for c in mine})
        for k, curve in enumerate(curves):
            pts = sorted((c for c in mine if (c["planner"], c["approach"], int(c["failures"])) == curve),
                         key=lambda c: c["planner_latency_s"])
            lat = [c["planner_latency_s"] for c in pts]
            colour = _COLOURS[k % len(_COLOURS)]
            ax.plot(lat, [c["diff_mean"] for c in pts], marker="o", color=colour,
                    label=f"{curve[1]} ({curve[0]}), f={curve[2]}")
            ax.fill_between(lat, [c["diff_q25"] for c in pts], [c["diff_q75"] for c in pts],
                            color=colour, alpha=0.15)
        ax.axhline(0.0, color="black", linewidth=0.8)
        positive = sorted({c["planner_latency_s"] for c in mine if c["planner_latency_s"] > 0})
        if len(positive) > 1 and positive[-1] / positive[0] > 20:  # a geometric sweep
            ax.set_xscale("symlog", linthresh=positive[0])
            ax.set_xlim(left=0.0)
        ax.set_xlabel("planner latency [s]")
        ax.set_ylabel(f"{mine[0]['reference'] if mine else 'reference'} - approach makespan [s]")
        ax.set_title(_label(inst))
        ax.legend(fontsize="x-small")
    return _save(fig, path, "When does local repair pay off? (> 0: approach shorter)")
