"""``mt-gym certify``: the stability certificate of every controller, as a table and a figure.

Certifies (:func:`mt_gym.analysis.certify.certify`, one code path for all) the controllers of
the robustness benchmark (:func:`mt_gym.benchmark.robustness.run.controller_specs`): the
paper's tanh-PD law with mt_gym's gains at its 1 ms period, the switched LQR (not its
delay-compensated and tracking
variants, which on the nominal plant are the LQR itself) and the trained agents given through
the hook of :func:`run_certify` (``mt-gym certify`` loads those of ``{agents_dir}/{algo}/{env}_{seed}/``,
trained on the plain and on the randomised plant, with
:func:`mt_gym.rl.agent.robustness_agents`). An agent's policy gradient comes from the agent
itself where it supplies one (its ``signed_excitation_gradient``, torch autograd for a
:class:`~mt_gym.rl.agent.TrainedAgent`), else from central differences (the residual and
tracking agents, the PD, the LQR); this module imports neither torch nor SB3. Only the
linearisation about each controller's own equilibrium is proved; the table's status says
whether the sampled region holds any rest start. Next to
each certificate it puts the benchmark's success rate and mean J on the nominal plant, read
from ``{benchmark_dir}/summary.json`` or, for controllers the benchmark does not run (the
randomised agents), from the ``nominal`` condition of ``{robustness_dir}/summary.json`` (the
same 60 cases); nothing is re-typed.

Every controller is certified on the nominal plant (the randomised agents too). Outputs in
``out_dir`` (each written atomically): ``certify.md`` (the table and what is proved and what is
sampled), ``certify.png`` and ``summary.json``. Existing outputs are replaced only with
``overwrite``; the README block between ``<!-- certify:start -->`` and ``<!-- certify:end -->``
is written only when ``update_readme`` names the file.
"""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ..analysis.certify import (
    GRADIENT_AGREEMENT,
    SETTLE_FROM,
    SETTLE_TIME,
    Certificate,
    certify,
)
from ..checks import require_non_negative_int
from ..files import RESULTS_ROOT, replace_marked_block, save_figure, write_text_atomic
from ..record_paths import recorded_path
from .agents import SHIPPED_AGENTS, ScoredAgent
from .exported import COMMITTED_POLICIES
from .robustness import RobustnessConfig
from .robustness.conditions import INFORMED_REFERENCES
from .robustness.run import controller_specs
from .tables import format_number, json_safe, relative_link

__all__ = ["CertifyConfig", "certify_controllers", "run_certify"]

OUTPUTS = ("certify.md", "certify.png", "summary.json")


@dataclass
class CertifyConfig:
    """Settings of :func:`run_certify` (the flags of ``mt-gym certify``)."""

    out_dir: str = f"{RESULTS_ROOT}/certify"
    """output folder"""
    agents_dir: str = SHIPPED_AGENTS
    """folder with {algo}/{env}_{seed}/ agents: 'shipped' for those installed with mt_gym,
    '' for none"""
    controllers: tuple[str, ...] = ()
    """only these controllers or families, e.g. pd-1ms lqr ppo-rand (none: all)"""
    policies: tuple[str, ...] = COMMITTED_POLICIES
    """exported policies ({family}_{seed}.npz files or glob patterns, mt_gym.benchmark.exported)
    scored beside the agents; none matching adds none (the default names results/jax's, from
    the repository's root); --policies alone: none; with --agents-dir '' none unless given"""
    benchmark_dir: str = "results/benchmark"
    """benchmark outputs whose summary.json gives success and J"""
    robustness_dir: str = "results/robustness"
    """robustness outputs, for the nominal success and J of controllers the benchmark lacks"""
    overwrite: bool = False
    """replace existing outputs in out_dir"""
    update_readme: str = ""
    """README whose certify block is rewritten ('' to leave it alone)"""
    n_directions: int = 2000
    """states sampled on and inside each level set (at least 10)"""
    seed: int = 0
    """seed of the sampling"""
    threads: int = 1
    """torch CPU threads (for the agents)"""
    progress: bool = True
    """show progress"""

    def __post_init__(self) -> None:
        require_non_negative_int("seed", self.seed)
        if require_non_negative_int("n_directions", self.n_directions) < 10:
            raise ValueError(f"n_directions must be an integer >= 10, got {self.n_directions!r}")

    def robustness_config(self) -> RobustnessConfig:
        """The robustness settings that select the same controllers (and load their agents)."""
        return RobustnessConfig(agents_dir=self.agents_dir, controllers=self.controllers,
                                policies=self.policies, threads=self.threads, progress=False)

    def occupied_outputs(self) -> list[str]:
        """The outputs already in ``out_dir``."""
        return [name for name in OUTPUTS if (Path(self.out_dir) / name).exists()]


def _gradient(policy: Any) -> Callable[[np.ndarray], np.ndarray] | None:
    """The agent's own gradient of its signed excitation (torch autograd for a trained agent),
    or ``None`` (central differences)."""
    grad = getattr(policy, "signed_excitation_gradient", None)
    if not getattr(policy, "signed", False) or grad is None:
        return None

    def torch_autograd(obs: np.ndarray) -> np.ndarray:
        return np.asarray(grad(obs), dtype=np.float64)

    return torch_autograd


def certify_controllers(config: CertifyConfig,
                        agents: Mapping[str, Sequence[ScoredAgent]] | None = None,
                        log: Callable[[str], None] | None = None,
                        ) -> list[tuple[str, str, Certificate, float]]:
    """``(name, family, Certificate, seconds)`` for every controller (module docstring)."""
    out = []
    for spec in controller_specs(config.robustness_config(), agents):
        if spec.name in INFORMED_REFERENCES:
            continue  # on the nominal plant they are the LQR itself: one certificate
        start = time.perf_counter()
        policy = spec.policy()
        with warnings.catch_warnings():
            warnings.filterwarnings("ignore", message="Solution may be inaccurate")
            cert = certify(policy, control_dt=spec.control_dt, name=spec.name,
                           gradient=_gradient(policy), n_directions=config.n_directions,
                           seed=config.seed)
        seconds = time.perf_counter() - start
        out.append((spec.name, spec.family, cert, seconds))
        if log is not None:
            log(f"{spec.name}: {cert.status} "
                f"({seconds:.1f} s)")
    return out


def _benchmark_scores(benchmark_dir: str, robustness_dir: str) -> dict[str, dict[str, Any]]:
    """``name -> {success, J, source}`` from the benchmark's and robustness' summaries."""
    scores: dict[str, dict[str, Any]] = {}
    rob = Path(robustness_dir, "summary.json")
    if rob.is_file():
        data = json.loads(rob.read_text())
        for name, entry in data.get("controllers", {}).items():
            nominal = entry.get("conditions", {}).get("nominal")
            if nominal:
                scores[name] = {"success": nominal["success_rate"], "J": nominal["J_mean"],
                                "source": "robustness (nominal)"}
    bench = Path(benchmark_dir, "summary.json")
    if bench.is_file():
        for run in json.loads(bench.read_text()).get("runs", []):
            scores[run["name"]] = {"success": run["success_rate"], "J": run["J_mean"],
                                   "source": "benchmark"}
    return scores


def _row(name: str, family: str, cert: Any, seconds: float,
         score: dict[str, Any] | None) -> dict[str, Any]:
    region = cert.region
    return {
        "name": name, "family": family, "control_dt": cert.control_dt,
        "structure": cert.structure, "certified": cert.certified, "stable": cert.stable,
        "equilibrium": cert.equilibrium.tolist(), "offset_m": cert.offset,
        "equilibrium_residual": cert.equilibrium_residual, "settled_m": list(cert.settled),
        "spectral_radii": list(cert.spectral_radii),
        "spectral_decay_per_s": (-math.log(max(cert.spectral_radii)) / cert.control_dt
                                 if cert.stable else math.nan),
        "decay_rate_per_s": cert.decay_rate,
        "lyapunov_status": None if cert.lyapunov is None else cert.lyapunov.solver_status,
        "gradient_method": cert.gradient_method,
        "gradient_discrepancy": cert.gradient_discrepancy,
        "region_level": None if region is None else region.level,
        "region_decay_per_s": (None if cert.region_lyapunov is None
                               else cert.region_lyapunov.certified_decay_rate),
        "rest_error_m": None if region is None else region.rest_error,
        "rest_radius_m": None if region is None else region.rest_radius,
        "max_error_m": None if region is None else region.max_error,
        "counterexample": (None if region is None or region.counterexample is None
                           else region.counterexample.tolist()),
        "counterexample_ratio": None if region is None else region.counterexample_ratio,
        "n_evaluated": None if region is None else region.n_evaluated,
        "reason": cert.reason, "status": cert.status, "statement": cert.statement(),
        "seconds": seconds,
        "success": None if score is None else score["success"],
        "J_mean": None if score is None else score["J"],
        "score_source": None if score is None else score["source"],
    }


def _g(value: float | None, digits: int = 3) -> str:
    """:func:`format_number`, with an infinite value (a failed certificate's ``-inf``) as
    ``–``: none, not a number."""
    finite = value is not None and math.isfinite(value)
    return format_number(value if finite else None, digits)


def _verdict(row: dict[str, Any]) -> str:
    """A few words for the table: what holds (:attr:`Certificate.status`) or why nothing is
    proved; the full reason is in the list below it."""
    if row["certified"]:
        return row["status"]
    if not row["spectral_radii"]:
        return "not proved: no equilibrium found"
    if row["reason"].startswith("the supplied gradient"):
        return "not proved: policy gradient ambiguous"
    if not row["stable"]:
        return "not proved: unstable equilibrium"
    if row["lyapunov_status"] is not None:
        return "not proved: no common quadratic V"
    return "not proved"


def _mm(value: float | None) -> str:
    """Metres as millimetres to the micrometre (``–`` for none)."""
    if value is None or not math.isfinite(value):
        return "–"
    return f"{value * 1e3:.3f}".replace("-0.000", "0.000")


def _markdown(rows: list[dict[str, Any]], wall_time: float, png: str) -> str:
    """The table and the statements (``certify.md``; the README block is the same text)."""
    start = f"{SETTLE_FROM * 1e3:g} mm"
    offsets = [abs(r["offset_m"]) for r in rows if math.isfinite(r["offset_m"])]
    # Off target: farther than the micrometre the table prints.
    n_off = sum(x >= 5e-7 for x in offsets)
    worst_off = max(offsets, default=0.0)
    n_autograd = sum(r["gradient_method"] not in ("", "central differences") for r in rows)
    n_agent_diff = sum(r["gradient_method"] in ("", "central differences")
                       and r["family"] not in ("pd-1ms", "lqr") for r in rows)
    lines = [
        "## Stability certificates", "",
        "Every controller's sampled closed loop about its own equilibrium x*, which for "
        f"{n_off} of the {len(rows)} controllers lies off the target (up to "
        f"{worst_off * 1e3:.2g} mm, column x̃1*), by one code path "
        "(`mt_gym.analysis.certify.certify`): equilibrium by simulating "
        f"{SETTLE_TIME:g} s from rest at x̃1 = {start} and a root solve of `F(x) = x`; "
        "the linear modes `A_i = Φ_x + Φ_u,i ∂u/∂x` at it (exact step Jacobian; the "
        f"policy's gradient by torch autograd for the {n_autograd} agents that supply it, "
        "checked against central differences, whose disagreement beyond "
        f"{GRADIENT_AGREEMENT:.0e} (relative) gives no proof; by central differences for the "
        f"other {len(rows) - n_autograd} controllers, {n_agent_diff} of them agents), one per "
        "side of the signed-excitation switch "
        "`w = u1 - u2 = 0` as in eq. (22); a common quadratic Lyapunov function of the modes "
        "from the discrete LMI `A_iᵀPA_i ≺ e^{-2γh}P` with γ maximised by bisection; a region "
        "of attraction sampled on level sets of V and attacked by a counterexample search. "
        f"Generated by `mt-gym certify` in {wall_time:.0f} s.", "",
        "**Proved** (eigenvalue-verified), and only for the linearisation about x*: every "
        "mode is Schur and the verified P gives `V(A_i x) <= e^{-2γh} V(x)` for all of them, "
        "so the equilibrium of the switched linear loop is exponentially stable with decay "
        "γ. **Sampled only** (no proof): the region, the largest level of a verified V on "
        "which V decreased along the nonlinear loop (real policy, exact plant, excitations in "
        "[0, 1], physical states with activations in [0, 1]) at every state sampled or "
        "searched; reported as the rest starts it holds, |x̃1(0)| <= E about the target and "
        "|x̃1(0) - x̃1*| <= r about the equilibrium (E = 0 when the equilibrium is off target "
        "by more than r: the region then holds no rest start of the benchmark's kind). The "
        "region is that of the verified P (the LMI's at the largest decay, at half of it or "
        "at zero decay) that holds the most rest starts. The last column says which of "
        "these holds. All on the nominal plant.", "",
        f"| controller | h [ms] | x̃1* [mm] | x̃1 in the last {SETTLE_TIME / 10:g} s from rest at "
        f"{start} [mm] | ρ per mode | "
        "-ln ρ / h [1/s] | certified γ [1/s] | region: E [mm] | r [mm] | success | mean J [s] "
        "| certificate |",
        "|---|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lo, hi = r["settled_m"]
        lo_t, hi_t = _mm(lo), _mm(hi)
        settled = ("left the task" if not math.isfinite(lo) else
                   lo_t if lo_t == hi_t else f"{lo_t} to {hi_t}")
        radii = ", ".join(f"{x:.6g}" for x in r["spectral_radii"]) or "–"
        verdict = _verdict(r)
        success = "–" if r["success"] is None else f"{100 * r['success']:.0f} %"
        lines.append(
            f"| {r['name']} | {r['control_dt'] * 1e3:g} | {_mm(r['offset_m'])} | "
            f"{settled} | {radii} | {_g(r['spectral_decay_per_s'], 4)} | "
            f"{_g(r['decay_rate_per_s'], 4)} | {_mm(r['rest_error_m'])} | "
            f"{_mm(r['rest_radius_m'])} | {success} | {_g(r['J_mean'], 3)} | {verdict} |")
    lines += ["", "Success and mean J: the benchmark's (`summary.json` of `mt-gym benchmark`), "
              "for the randomised agents the nominal condition of `mt-gym robustness` (the same "
              "60 cases). Per controller:", ""]
    lines += [f"* {r['statement']}" for r in rows]
    lines += ["", f"![certify]({png})", ""]
    return "\n".join(lines)


def _plot(path: Path, rows: list[dict[str, Any]]) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = [r["name"] for r in rows]
    x = np.arange(len(rows))
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(9, 6.5), sharex=True)
    for k, r in enumerate(rows):
        for rho in r["spectral_radii"]:
            ax1.plot(k, rho, "o", color="tab:green" if r["certified"] else "tab:red")
    ax1.axhline(1.0, color="black", lw=0.8, ls="--")
    ax1.set_yscale("log")
    ax1.set_ylabel("spectral radius per mode")
    ax1.set_title("linear modes at the equilibrium (green: linearisation proved, red: not)")
    E = [r["rest_error_m"] or 0.0 for r in rows]
    R = [r["rest_radius_m"] or 0.0 for r in rows]
    ax2.bar(x - 0.2, np.array(R) * 1e3, 0.4, label="r: rest starts about x̃1*")
    ax2.bar(x + 0.2, np.array(E) * 1e3, 0.4, label="E: rest starts about the target")
    ax2.set_yscale("symlog", linthresh=1e-3)
    ax2.set_ylabel("sampled region [mm]")
    ax2.legend(fontsize=8)
    ax2.set_xticks(x, names, rotation=45, ha="right")
    fig.tight_layout()
    save_figure(fig, path)
    plt.close(fig)


def run_certify(config: CertifyConfig,
                agents: Mapping[str, Sequence[ScoredAgent]] | None = None) -> dict[str, Any]:
    """Certify every controller and write the outputs of the module docstring.

    Parameters
    ----------
    config : CertifyConfig
    agents : mapping, optional
        Env id -> its trained agents (:func:`mt_gym.rl.agent.robustness_agents`), as in
        :func:`mt_gym.benchmark.robustness.run_robustness`.

    Raises
    ------
    ValueError
        If ``out_dir`` already holds an output and ``overwrite`` is false.

    Returns
    -------
    dict
        The summary (also ``summary.json``).
    """
    out = Path(config.out_dir)
    existing = config.occupied_outputs()
    if existing and not config.overwrite:
        raise ValueError(f"out_dir {out} already holds {', '.join(existing)}; pass "
                         "--overwrite (overwrite=True) to replace them")
    t0 = time.perf_counter()

    def log(text: str) -> None:
        if config.progress:
            print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    results = certify_controllers(config, agents, log=log)
    scores = _benchmark_scores(config.benchmark_dir, config.robustness_dir)
    rows = [_row(name, family, cert, seconds, scores.get(name))
            for name, family, cert, seconds in results]
    wall = round(time.perf_counter() - t0, 1)  # as summary.json keeps it: one rounding for both
    png = out / "certify.png"
    _plot(png, rows)
    write_text_atomic(out / "certify.md", _markdown(rows, wall, png.name))
    if config.update_readme:
        readme = Path(config.update_readme)
        block = _markdown(rows, wall, relative_link(png, readme.parent))
        replace_marked_block(readme, "certify", block)
    summary = {"controllers": rows, "wall_time_s": wall,
               "agents_dir": recorded_path(config.agents_dir)}
    write_text_atomic(out / "summary.json", json.dumps(json_safe(summary), indent=1))
    log(f"outputs written to {out}")
    return summary
