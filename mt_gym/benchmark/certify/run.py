"""Certifying every controller (:func:`run_certify`); the outputs are :mod:`.report`'s."""

from __future__ import annotations

import json
import math
import time
import warnings
from collections.abc import Callable, Mapping, Sequence
from pathlib import Path
from typing import Any

import numpy as np

from ...analysis.certificate import Certificate, certify
from ...record_paths import recorded_path
from ..learned import ScoredAgent
from ..robustness.conditions import INFORMED_CONTROLLERS
from ..robustness.run import controller_specs
from .config import OUTPUTS, CertifyConfig
from .report import write_report

__all__ = ["certify_controllers", "run_certify"]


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
        if spec.name in INFORMED_CONTROLLERS:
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


def run_certify(config: CertifyConfig,
                agents: Mapping[str, Sequence[ScoredAgent]] | None = None) -> dict[str, Any]:
    """Certify every controller and write the outputs of the module docstring: those of
    ``config``, and the trained ``agents`` as :func:`mt_gym.benchmark.robustness.run_robustness`
    takes them (env id -> its agents, which ``mt-gym certify`` loads from ``config.agents_dir``;
    none by default).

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
    config.refuse_existing(OUTPUTS)
    t0 = time.perf_counter()

    def log(text: str) -> None:
        if config.progress:
            print(f"[{time.perf_counter() - t0:6.1f} s] {text}", flush=True)

    results = certify_controllers(config, agents, log=log)
    scores = _benchmark_scores(config.benchmark_dir, config.robustness_dir)
    rows = [_row(name, family, cert, seconds, scores.get(name))
            for name, family, cert, seconds in results]
    wall = round(time.perf_counter() - t0, 1)  # as summary.json keeps it: one rounding for both
    summary = {"controllers": rows, "wall_time_s": wall,
               "agents_dir": recorded_path(config.agents_dir)}
    write_report(summary, out, config.update_readme)
    log(f"outputs written to {out}")
    return summary
