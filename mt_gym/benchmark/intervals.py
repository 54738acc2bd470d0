r"""The benchmark's learned families aggregated over their seeds as the field reports RL results
(Agarwal et al. 2021, the statistics of ``rliable``): interquartile means with
stratified-bootstrap confidence intervals, performance profiles, and the probability of
improvement over the switched LQR.

A family's scores form a matrix of ``runs x tasks``: one run per training seed, one task per
benchmark case. The statistics:

* **IQM** of ``J / J*`` (lower is better) and of success (1 if the case succeeded): the mean of
  the middle 50 % of the ``runs x tasks`` scores (``rliable.metrics.aggregate_iqm``);
* its **95 % interval**, percentile method of the stratified bootstrap (runs resampled with
  replacement within each task, :data:`REPS` replications, seed :data:`SEED`; rliable's
  ``StratifiedBootstrap``);
* the **performance profile** ``P(J / J* <= τ)`` over runs and tasks, with its interval;
* the **probability of improvement** over the switched LQR, ``P(J_family < J_lqr)``: per case
  the Mann-Whitney statistic of the family's runs against the LQR's one run (ties count
  half), averaged over the cases (``rliable.metrics.probability_of_improvement``), with its
  interval.

They are computed here with numpy rather than by ``rliable`` itself: rliable 1.2.0 requires
``arch < 8``, and arch 7 does not import with the pandas 3 of this stack (arch 8 does, but
rliable refuses it), so rliable does not install cleanly. Sums are exactly rounded
(:func:`math.fsum`) and the resampling is numpy's PCG64, so every figure is the same on any
CPU.

A family with few seeds gets wide or, with one seed, no interval (the table says how many);
the analytic controllers are deterministic, one run each.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from typing import Any

import numpy as np
from numpy.typing import NDArray

__all__ = ["improvement", "interval_estimates", "iqm"]

#: Bootstrap replications, and the seed that makes the intervals reproducible.
REPS, SEED = 5000, 0
#: Thresholds of the performance profiles, ``J / J*``.
TAUS = np.round(np.linspace(1.0, 3.0, 41), 4)
#: Rows of the table besides the learned families: the reference of the improvement.
BASELINE = "lqr"

Matrix = NDArray[np.float64]


def score_matrices(rows: Iterable[Mapping[str, Any]], families: Iterable[str],
                   ) -> dict[str, dict[str, Matrix]]:
    """``family -> {"ratio": J/J*, "success": 0/1}``, each ``(runs, cases)``, from the rows of
    ``benchmark.csv`` (strings, as :mod:`csv` reads them); cases without ``J*`` are left out,
    and so are families without a run on every case that has one."""
    rows = [dict(r) for r in rows]
    bound = {r["case"]: float(r["J"]) for r in rows
             if r["controller"] == "optimal" and r["status"] == "ok"}
    cases = [c for c in dict.fromkeys(r["case"] for r in rows) if c in bound]
    by_run: dict[str, dict[str, dict[str, Mapping[str, Any]]]] = {}
    for r in rows:
        if r["case"] in bound and r["status"] == "ok":
            by_run.setdefault(r["family"], {}).setdefault(r["controller"], {})[r["case"]] = r
    out: dict[str, dict[str, Matrix]] = {}
    for family in families:
        runs = [run for run in by_run.get(family, {}).values() if len(run) == len(cases)]
        if not runs:
            continue
        out[family] = {
            "ratio": np.array([[float(run[c]["J"]) / bound[c] for c in cases] for run in runs]),
            "success": np.array([[float(run[c]["success"]) for c in cases] for run in runs]),
        }
    return out


def iqm(scores: NDArray[np.float64]) -> float:
    """Interquartile mean of all ``scores``: the mean of the middle half, the quarter at each
    end trimmed (``scipy.stats.trim_mean(scores, 0.25, axis=None)``)."""
    x = np.sort(np.asarray(scores, dtype=np.float64).ravel())
    cut = int(0.25 * x.size)
    middle = x[cut:x.size - cut]
    return math.fsum(middle.tolist()) / middle.size


def improvement(x: Matrix, y: Matrix) -> float:
    """``P(X < Y)`` for lower-is-better scores ``x`` (runs, tasks) and ``y`` (runs', tasks):
    per task the Mann-Whitney U of the pairs, ties half, over ``n m``; the mean over tasks."""
    less = (x[:, None, :] < y[None, :, :]).sum(axis=(0, 1))
    ties = (x[:, None, :] == y[None, :, :]).sum(axis=(0, 1))
    per_task = (less + 0.5 * ties) / (x.shape[0] * y.shape[0])
    return math.fsum(per_task.tolist()) / per_task.size


def _resampled(scores: Matrix, rng: np.random.Generator) -> NDArray[np.float64]:
    """:data:`REPS` stratified-bootstrap copies of ``scores`` (runs resampled per task)."""
    runs, tasks = scores.shape
    picks = rng.integers(0, runs, size=(REPS, runs, tasks))
    return scores[picks, np.arange(tasks)]


def _percentiles(values: NDArray[np.float64]) -> tuple[Any, Any]:
    """The 95 % percentile interval along the first axis."""
    lo, hi = np.percentile(values, [2.5, 97.5], axis=0)
    return lo, hi


def interval_estimates(matrices: Mapping[str, Mapping[str, Matrix]]) -> dict[str, Any]:
    """Every family's IQMs, profile and (except the baseline's) probability of improvement
    over :data:`BASELINE`, with 95 % intervals: a JSON-ready dict (module docstring)."""
    base = matrices.get(BASELINE)
    out: dict[str, Any] = {"reps": REPS, "seed": SEED, "taus": TAUS.tolist(), "families": {}}
    for family, m in matrices.items():
        # One generator per family and statistic: a figure does not depend on the others.
        entry: dict[str, Any] = {"n_runs": int(m["ratio"].shape[0]),
                                 "n_cases": int(m["ratio"].shape[1])}
        for key in ("ratio", "success"):
            boot = _resampled(m[key], np.random.default_rng(SEED))
            lo, hi = _percentiles(np.array([iqm(b) for b in boot]))
            entry[f"{key}_iqm"] = [iqm(m[key]), float(lo), float(hi)]
        boot = _resampled(m["ratio"], np.random.default_rng(SEED))
        counts = (boot[:, :, :, None] <= TAUS).sum(axis=(1, 2)) / m["ratio"].size
        lo, hi = _percentiles(counts)
        point = (m["ratio"][:, :, None] <= TAUS).sum(axis=(0, 1)) / m["ratio"].size
        entry["profile"] = [point.tolist(), lo.tolist(), hi.tolist()]
        if base is not None and family != BASELINE:
            rng = np.random.default_rng(SEED)
            pairs = zip(_resampled(m["ratio"], rng), _resampled(base["ratio"], rng), strict=True)
            lo, hi = _percentiles(np.array([improvement(x, y) for x, y in pairs]))
            entry["improvement_over_lqr"] = [improvement(m["ratio"], base["ratio"]),
                                             float(lo), float(hi)]
        out["families"][family] = entry
    return out


def _interval(values: list[float], digits: int = 3, percent: bool = False) -> str:
    point, lo, hi = (100 * v if percent else v for v in values)
    if percent:
        return f"{point:.0f} % [{lo:.0f}, {hi:.0f}]"
    return f"{point:.{digits}g} [{lo:.{digits}g}, {hi:.{digits}g}]"


def interval_markdown(estimates: Mapping[str, Any], labels: Mapping[str, str]) -> str:
    """The table of :func:`interval_estimates` (``intervals.md``), ``labels`` naming the ids."""
    lines = [
        "| id | family | runs | IQM J / J* [95 % CI] | IQM success [95 % CI] "
        "| P(better than `lqr`) [95 % CI] | P(J / J* <= 1.1) |",
        "|---|---|---|---|---|---|---|",
    ]
    k = int(np.argmin(np.abs(np.asarray(estimates["taus"]) - 1.1)))
    for family, e in estimates["families"].items():
        improvement = e.get("improvement_over_lqr")
        lines.append(
            f"| `{family}` | {labels.get(family, family)} | {e['n_runs']} | "
            f"{_interval(e['ratio_iqm'])} | {_interval(e['success_iqm'], percent=True)} | "
            f"{'–' if improvement is None else _interval(improvement, 2)} | "
            f"{e['profile'][0][k]:.2f} |")
    lines += [
        "",
        f"Runs x cases per family (one run per training seed, {_n_cases(estimates)} cases with "
        "J*); the analytic controllers are one deterministic run. IQM: the mean of the middle "
        "50 % of the runs x cases scores (Agarwal et al. 2021). Intervals: 95 %, percentile "
        f"stratified bootstrap over runs within each case, {estimates['reps']} replications, "
        f"seed {estimates['seed']} (rliable's statistics); a bootstrap of 3 runs understates the "
        "spread between seeds, and with 1 run the interval is the point. P(better than `lqr`): "
        "per case the fraction of the family's runs with a lower J than the LQR's (ties half), "
        "averaged over the cases. The profiles: `performance_profiles.png`.",
    ]
    return "\n".join(lines) + "\n"


def _n_cases(estimates: Mapping[str, Any]) -> int:
    return max((e["n_cases"] for e in estimates["families"].values()), default=0)


def plot_profiles(estimates: Mapping[str, Any], path: Any) -> None:
    """The performance profiles with their 95 % bands (``performance_profiles.png``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from ..outputs import save_figure

    taus = np.asarray(estimates["taus"])
    fig, ax = plt.subplots(figsize=(7, 4.2))
    for family, e in estimates["families"].items():
        point, lo, hi = (np.asarray(v) for v in e["profile"])
        (line,) = ax.plot(taus, point, label=f"{family} ({e['n_runs']} runs)")
        if e["n_runs"] > 1:
            ax.fill_between(taus, lo, hi, color=line.get_color(), alpha=0.2, lw=0)
    ax.set_xlabel("τ (J / J*)")
    ax.set_ylabel("fraction of runs x cases with J / J* <= τ")
    ax.set_xlim(taus[0], taus[-1])
    ax.set_ylim(0.0, 1.0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=7, loc="lower right")
    ax.set_title("performance profiles, 95 % stratified-bootstrap bands")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)
