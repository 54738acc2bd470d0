"""The paper's analysis, Figs. 4-7 and the report in one call, :func:`reproduce` (the
computation behind ``mt-gym reproduce``).

Writes PNGs and ``report.md`` into ``out`` (``results/paper/`` by default) and rewrites the
README block between ``<!-- reproduce:start -->`` and ``<!-- reproduce:end -->``.
"""

from __future__ import annotations

import os
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..controllers import SwitchedTanhPD
from ..files import replace_marked_block, write_text_atomic
from ..plant import PlantParams
from .attraction import check_by_simulation, estimate_region_of_attraction
from .design import DECAY_TOLERANCE, design_gains
from .lyapunov import paper_lyapunov_matrix, verify_lyapunov
from .root_locus import root_locus
from .sampled import max_stable_period, sampled_spectral_radius
from .simulate import simulate_linear, simulate_nonlinear
from .stability import PDGains, closed_loop_matrices, decay_rate, is_hurwitz

__all__ = ["ReproduceConfig", "reproduce"]


@dataclass
class ReproduceConfig:
    """Settings of :func:`reproduce` (the flags of ``mt-gym reproduce``)."""

    out: str | Path = "results/paper"
    """folder for the PNGs and report.md"""
    quick: bool = False
    """short simulations and coarse sampling (a smoke test)"""
    readme: str | Path = "README.md"
    """README whose reproduce block is rewritten"""
    no_readme: bool = False
    """leave the README alone"""

def _fmt_eigs(A: np.ndarray) -> str:
    eigs = np.sort_complex(np.linalg.eigvals(A))
    return ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" if abs(e.imag) > 0 else f"{e.real:.6g}"
                     for e in eigs)


def _matrix_md(M: np.ndarray) -> str:
    rows = ["| " + " | ".join(f"{v:.5g}" for v in row) + " |" for row in M]
    return "\n".join(["| " + " | ".join(f"x{k + 1}" for k in range(M.shape[1])) + " |",
                      "|" + "---|" * M.shape[1]] + rows)


def _figures(out: Path, nl, lin, cert, loci, hs, rhos, control_dt, h_max) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    names = []

    def save(fig, name):
        fig.tight_layout()
        fig.savefig(out / name, dpi=110)
        plt.close(fig)
        names.append(name)

    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.plot(nl.t, nl.x[:, 0] * 100, "--", label="nonlinear (18)")
    ax.plot(lin.t, lin.x[:, 0] * 100, label="linearised (22)")
    ax.set(xlabel="t [s]", ylabel="x̃1 [cm]", title="Fig. 4: position error")
    ax.legend()
    save(fig, "fig4_position_error.png")
    for k, name in ((0, "fig5_u1.png"), (1, "fig6_u2.png")):
        fig, ax = plt.subplots(figsize=(6, 3.2))
        ax.plot(nl.t, nl.u[:, k], "--", label="nonlinear (18)")
        ax.plot(lin.t, lin.u[:, k], label="linearised (22)")
        ax.set(xlabel="t [s]", ylabel=f"u{k + 1} [-]",
               title=f"Fig. {5 + k}: excitation u{k + 1}")
        ax.legend()
        save(fig, name)
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.semilogy(nl.t, cert.V(nl.x), "--", label="V along (18)")
    ax.semilogy(lin.t, cert.V(lin.x), label="V along (22)")
    for ts in nl.switch_times:
        ax.axvline(ts, ls="--", lw=0.6, color="C0")
    for ts in lin.switch_times:
        ax.axvline(ts, lw=0.6, color="C1", alpha=0.6)
    ax.set(xlabel="t [s]", ylabel="V(x) [-]", title="Fig. 7: common Lyapunov function")
    ax.legend()
    save(fig, "fig7_lyapunov.png")
    fig, axes = plt.subplots(1, 2, figsize=(9, 3.6))
    for ax, rl in zip(axes, loci, strict=True):
        p = rl.poles
        ax.plot(p.real, p.imag, ".", ms=1.5)
        ax.axvline(0.0, color="k", lw=0.6)
        ax.set(xlim=(-2.0, 1.0), ylim=(-15, 15), xlabel="Re λ [1/s]", ylabel="Im λ [1/s]",
               title=f"Root locus of (23), A{rl.region}, {rl.gain} varies")
    save(fig, "root_locus.png")
    fig, ax = plt.subplots(figsize=(6, 3.2))
    ax.semilogx(np.array(hs) * 1e3, rhos)
    ax.axhline(1.0, color="k", lw=0.6)
    ax.axvline(control_dt * 1e3, ls=":", color="C2", label=f"declared control_dt {control_dt*1e3:g} ms")
    ax.axvline(h_max * 1e3, ls="--", color="C3", label=f"limit {h_max*1e3:.3g} ms")
    ax.set(xlabel="control period h [ms]", ylabel="spectral radius ρ [-]",
           title="Sampled-data (ZOH) closed loop", ylim=(0.9995, 1.0005))
    ax.legend()
    save(fig, "sampled_data.png")
    return names


def reproduce(config: ReproduceConfig) -> list[str]:
    """Run the reproduction and write its outputs (module docstring); return the figure files.
    """
    warnings.filterwarnings("ignore", message="Solution may be inaccurate")
    out = Path(config.out)
    out.mkdir(parents=True, exist_ok=True)
    quick = config.quick
    readme = Path(config.readme)

    params = PlantParams()
    pd = SwitchedTanhPD(params=params)
    gains = PDGains.of(pd)
    design = design_gains(params)
    A1, A2 = closed_loop_matrices(params, gains)
    cert = design.certificate if design.gains == gains else None
    if cert is None:
        from .lyapunov import common_lyapunov

        cert = common_lyapunov([A1, A2])
    paper = {s: verify_lyapunov(paper_lyapunov_matrix(s), [A1, A2]) for s in (-1.0, 1.0)}
    loci = [root_locus(params, gains, region=r, gain="kp") for r in (1, 2)]
    h_max = max_stable_period(params, gains)
    hs = np.geomspace(2e-4, 5e-3, 40 if quick else 120)
    rhos = [sampled_spectral_radius(params, gains, h) for h in hs]
    rho_ctrl = sampled_spectral_radius(params, gains, pd.control_dt)
    t_final = 10.0 if quick else 60.0
    n = 501 if quick else 3001
    nl = simulate_nonlinear(params, gains, t_final=t_final, n_samples=n)
    lin = simulate_linear(params, gains, t_final=t_final, n_samples=n)
    roa = estimate_region_of_attraction(params, gains, cert,
                                        **({"n_directions": 200, "n_refine": 1, "n_bisect": 2}
                                           if quick else {}))
    sim = check_by_simulation(params, gains, cert, roa, **(
        {"n_inside": 1, "t_final": 3.0} if quick else {"n_inside": 3, "t_final": 30.0}))
    figs = _figures(out, nl, lin, cert, loci, hs, rhos, pd.control_dt, h_max)

    m = params.muscle1
    kp_int = loci[0].hurwitz_interval()
    lines = [
        "# Reproduction of Salinas-Avila & Moreno-Valenzuela",
        "",
        f"Generated by `mt-gym reproduce{' --quick' if quick else ''}`; every number below is "
        "computed by that command.",
        "",
        "## Parameters (SI; lengths used as printed, in metres)",
        f"- L0M = {m.optimal_fiber_length} m, LsT = {m.tendon_slack_length} m, "
        f"F0M = {m.max_isometric_force} N, τc = {m.time_scale} s, τact = {m.activation_time} s, "
        f"τdact = {m.deactivation_time} s; M = {params.mass} kg, Fv = {params.viscosity} N s/m",
        f"- k = {m.stiffness:.6g} N/m, b = {m.force_decay_rate:.6g} 1/s, "
        f"g = {m.force_rate_per_activation:.6g} N/s, c1 = {m.c1:.6g}, c2 = {m.c2:.6g}, "
        f"c3 = {m.c3:.6g} 1/s",
        "",
        "## Gains",
        f"- Default of `SwitchedTanhPD`: kp = {gains.kp:g} 1/m, kv = {gains.kv:g} s/m, "
        f"μ1 = {gains.mu1:g}, μ2 = {gains.mu2:g}",
        f"- `design_gains()`: kp = {design.gains.kp:g}, kv = {design.gains.kv:g} "
        f"(default matches design: {design.gains == gains}); worst-case decay rate "
        f"{design.decay_rate:.4f} 1/s, within {DECAY_TOLERANCE:.0%} (before rounding) of the "
        f"supremum {design.best_decay_rate:.4f} 1/s approached at kp = {design.best_gains.kp:.3g}, "
        f"kv = {design.best_gains.kv:.4g}",
        f"- Root locus in kp (kv fixed): A1, A2 Hurwitz for kp in "
        f"[{kp_int[0]:.3g}, {kp_int[1]:.3g}] 1/m on the swept range" if kp_int else
        "- Root locus in kp: never Hurwitz on the swept range",
        "",
        "## Eigenvalues of eq. (22) [1/s]",
        f"- A1: {_fmt_eigs(A1)}",
        f"- A2: {_fmt_eigs(A2)}",
        f"- Hurwitz: {is_hurwitz([A1, A2])}; worst-case decay rate {decay_rate([A1, A2]):.4f} 1/s",
        "",
        "## Common Lyapunov function V = xᵀPx (LMI, cvxpy/Clarabel, balanced states)",
        f"- verified: **{cert.verified}** (solver said: {cert.solver_status}; not relied on)",
        f"- λmin(P̃)/λmax(P̃) = {cert.p_min_eig:.3e}; λmax(Q̃i)/‖Q̃i‖ = "
        + ", ".join(f"{v:.3e}" for v in cert.lmi_max_eig)
        + f"; certified decay rate V̇ ≤ -2γV with γ = {cert.certified_decay_rate:.4f} 1/s; "
        f"tolerance {cert.tolerance:.1e}",
        f"- scaling D = {np.array2string(cert.scale, precision=4)}",
        "",
        "P (physical coordinates):",
        "",
        _matrix_md(cert.P),
        "",
        "### The damaged P of eq. (26)",
    ]
    for s, c in paper.items():
        lines.append(
            f"- reading P36 sign {'-' if s < 0 else '+'}, P55 = 0.82876: certifies the default "
            f"gains: **{c.verified}** (λmin(P̃)/λmax = {c.p_min_eig:.3e}, λmax(Q̃i)/‖Q̃i‖ = "
            + ", ".join(f"{v:.3e}" for v in c.lmi_max_eig) + ")")
    lines += [
        "",
        "## Sampled-data limit (zero-order hold)",
        f"- largest stable control period: **{h_max * 1e3:.3f} ms**",
        f"- spectral radius at the PD's declared control_dt = {pd.control_dt * 1e3:g} ms: "
        f"{rho_ctrl:.8f} (decay rate {-np.log(rho_ctrl) / pd.control_dt:.4f} 1/s)",
        "",
        f"## Simulation from x̃1(0) = 0.05 m, {t_final:g} s",
    ]
    for tr in (nl, lin):
        lines.append(
            f"- {tr.model}: settling time to 1 mm {tr.settling_time():.2f} s, ISE "
            f"{tr.ise():.4e} m² s (first 3 s: {tr.ise(3.0):.4e}), {len(tr.switch_times)} "
            f"switches, u1 in [{tr.u[:, 0].min():.3g}, {tr.u[:, 0].max():.3g}], "
            f"u2 in [{tr.u[:, 1].min():.3g}, {tr.u[:, 1].max():.3g}]")
    lines += [
        "",
        "## Region of attraction of (18) (sampled estimate, beyond the paper)",
        f"- largest level with V̇ < 0 on all sampled states: c = {roa.level:.4g} "
        f"(V of the paper's initial state: {float(cert.V(np.r_[0.05, np.zeros(5)])):.4g}); "
        f"largest |x̃1| inside: {roa.max_error * 100:.3g} cm",
        f"- simulation from {len(sim['inside_monotone'])} state(s) on V = 0.9c: V monotone "
        f"{sim['inside_monotone']}, V(T)/V(0) = "
        + ", ".join(f"{r:.3g}" for r in sim["inside_ratio"]),
    ]
    if "outside_initial_rate" in sim:
        lines.append(
            f"- from 1.1 × a state where V̇ ≥ 0: V̇/V(0) = {sim['outside_initial_rate']:.3g} "
            f"1/s, V(T)/V(0) = {sim['outside_ratio']:.3g} (the estimate is conservative)")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    write_text_atomic(out / "report.md", "\n".join(lines) + "\n")

    if not config.no_readme and readme.exists():
        rel = os.path.relpath(out.resolve(), readme.resolve().parent)
        block = [
            "## Reproducing the paper",
            "",
            f"`mt-gym reproduce{' --quick' if quick else ''}` regenerates this section, the "
            f"figures and [the full report]({rel}/report.md).",
            "",
            f"- default gains kp = {gains.kp:g} 1/m, kv = {gains.kv:g} s/m, μ1 = μ2 = 1; "
            f"worst-case decay rate of A1, A2: {decay_rate([A1, A2]):.4f} 1/s",
            f"- common Lyapunov function verified: {cert.verified} (γ = "
            f"{cert.certified_decay_rate:.4f} 1/s); the P of eq. (26) certifies these gains: "
            f"{any(c.verified for c in paper.values())}",
            f"- largest stable ZOH control period: {h_max * 1e3:.3f} ms",
            f"- from x̃1(0) = 5 cm: settling to 1 mm in {nl.settling_time():.2f} s along (18), "
            f"{lin.settling_time():.2f} s along (22); ISE {nl.ise():.3e} m² s",
            f"- region of attraction estimate: V ≤ {roa.level:.4g} (|x̃1| ≤ "
            f"{roa.max_error * 100:.3g} cm)",
            "",
        ] + [f"![{f}]({rel}/{f})" for f in figs]
        replace_marked_block(readme, "reproduce", "\n".join(block))
    return figs
