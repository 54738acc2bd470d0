"""The report, the figures and the README block of ``mt-gym reproduce``, written from the
:class:`~mt_gym.analysis.reproduce.Reproduction` that :func:`mt_gym.analysis.reproduce.reproduce`
returns (the analysis computes; this module writes)."""

from __future__ import annotations

import os
from pathlib import Path

import numpy as np

from ..analysis.centimetres import PLACED_POLES
from ..analysis.design import DECAY_TOLERANCE
from ..analysis.paper_p import BAND_FACTOR
from ..analysis.reproduce import RESOLVE_PERTURBATION, Reproduction
from ..outputs import replace_marked_block, save_figure, write_text_atomic

__all__ = []


def write_reproduction(r: Reproduction, out: str | Path, readme: str | Path = "") -> list[str]:
    """Write the figures and ``report.md`` into ``out`` and, if ``readme`` names a file that
    exists, its block between ``<!-- reproduce:start -->`` and ``<!-- reproduce:end -->``;
    return the figure files."""
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    figs = _figures(out, r.nl, r.lin, r.cert, r.loci, r.hs, r.rhos, r.pd.control_dt, r.h_max,
                    r.past)
    write_text_atomic(out / "report.md", report_markdown(r, figs))
    if readme and Path(readme).exists():
        rel = os.path.relpath(out.resolve(), Path(readme).resolve().parent)
        replace_marked_block(Path(readme), "reproduce", readme_block(r, rel, figs))
    return figs


def _fmt_eigs(A: np.ndarray) -> str:
    eigs = np.sort_complex(np.linalg.eigvals(A))
    return ", ".join(f"{e.real:.4g}{e.imag:+.4g}j" if abs(e.imag) > 0 else f"{e.real:.6g}"
                     for e in eigs)


def _shared_digits(values: list[float] | np.ndarray, most: int = 5) -> str | None:
    """The leading digits that all ``values`` share, truncated, as ``-1.234…e+04`` (at most
    ``most`` digits; ``None`` if not even the sign, the decade and the first digit agree).

    Any number between the smallest and the largest of ``values`` has these digits too, so a
    result that lands inside their spread prints the same.
    """
    v = np.asarray(values, dtype=np.float64)
    if not np.all(np.isfinite(v)) or np.any(v == 0.0) or len(set(np.sign(v))) > 1:
        return None
    a = np.abs(v)
    exps = np.floor(np.log10(a))
    if np.ptp(exps) > 0:
        return None
    e = int(exps[0])
    mant = a / 10.0 ** e
    shared = 0
    for d in range(1, most + 1):
        cut = np.floor(mant * 10.0 ** (d - 1))
        if np.ptp(cut) > 0:
            break
        shared = d
    if shared == 0:
        return None
    digits = f"{int(np.floor(mant[0] * 10.0 ** (shared - 1))):d}"
    body = digits[0] + ("." + digits[1:] if shared > 1 else "")
    tail = "" if shared == most and np.ptp(mant) == 0.0 else "…"
    return f"{'-' if v[0] < 0 else ''}{body}{tail}e{e:+03d}"


def _matrix_md(M: np.ndarray) -> str:
    rows = ["| " + " | ".join(f"{v:.5g}" for v in row) + " |" for row in M]
    return "\n".join(["| " + " | ".join(f"x{k + 1}" for k in range(M.shape[1])) + " |",
                      "|" + "---|" * M.shape[1]] + rows)


def _figures(out: Path, nl, lin, cert, loci, hs, rhos, control_dt, h_max, past) -> list[str]:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    import matplotlib.ticker

    names = []

    def save(fig, name):
        fig.tight_layout()
        save_figure(fig, out / name, dpi=110)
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
    # Between the limit and the first period at which the nonlinear loop left the feasible
    # range, it settled onto a bounded oscillation instead (past_the_limit).
    diverged = [run.dt for run in past if np.isfinite(run.exit_time).any()]
    bounded = [run.dt for run in past if not np.isfinite(run.exit_time).any()
               and (not diverged or run.dt < min(diverged))]
    if bounded:
        ax.axvspan(h_max * 1e3, max(bounded) * 1e3, color="C3", alpha=0.12,
                   label=f"PD on eq. (14): bounded oscillation (simulated to "
                         f"{max(bounded) * 1e3:g} ms)")
    if diverged:
        ax.axvline(min(diverged) * 1e3, ls="-.", color="C3",
                   label=f"leaves the feasible range from {min(diverged) * 1e3:g} ms")
    ax.set(xlabel="control period h [ms]", ylabel="spectral radius ρ [-]",
           title="Sampled-data (ZOH) closed loop", ylim=(0.9995, 1.0005))
    # Plain decimal ticks: the default log labels (2×10⁻¹, 3×10⁻¹, ...) overlap.
    ticks = [t for t in (0.2, 0.5, 1.0, 2.0, 5.0) if hs[0] * 1e3 <= t <= hs[-1] * 1e3]
    ax.set_xticks(ticks, [f"{t:g}" for t in ticks])
    ax.xaxis.set_minor_formatter(matplotlib.ticker.NullFormatter())
    ax.ticklabel_format(axis="y", useOffset=False)
    ax.legend(fontsize=8, loc="upper left")
    save(fig, "sampled_data.png")
    return names


def _decade(x: float) -> str:
    """The power of ten just above ``x`` > 0, as ``1e-04``."""
    return f"1e{int(np.floor(np.log10(x))) + 1:+03d}"


def _shared_matrix_md(Ms: list[np.ndarray]) -> str:
    """:func:`_matrix_md` of several solves of one matrix, each entry to its shared digits."""
    stack = np.array(Ms)
    n = stack.shape[2]
    rows = ["| " + " | ".join(_shared_digits(stack[:, i, j]) or "?" for j in range(n)) + " |"
            for i in range(stack.shape[1])]
    return "\n".join(["| " + " | ".join(f"x{k + 1}" for k in range(n)) + " |",
                      "|" + "---|" * n] + rows)


def report_markdown(r: Reproduction, figs: list[str]) -> str:
    """The text of ``report.md``, linking the figure files ``figs``."""
    quick, params, gains, design, pd = r.quick, r.params, r.gains, r.design, r.pd
    A1, A2, cert, paper, peak, best_cert = r.A1, r.A2, r.cert, r.paper, r.peak, r.best_cert
    Z1, Z2, p26, p26_pd, p26_h, cm, past = r.Z1, r.Z2, r.p26, r.p26_pd, r.p26_h, r.cm, r.past
    h_max, rho_ctrl, t_final, nl, lin, roa, sim = (r.h_max, r.rho_ctrl, r.t_final, r.nl, r.lin,
                                                   r.roa, r.sim)
    m = params.muscle1
    kp_int = r.kp_interval
    resolves = r.cert_resolves
    solves = [cert, *resolves]

    def shared(values: list[float]) -> str:
        return _shared_digits(values) or "? (no digit shared)"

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
        f"(default matches design: {design.gains == gains}): the largest kp whose best "
        f"decay rate over kv is within {DECAY_TOLERANCE:.0%} of the best its kp grid finds "
        f"({design.best_decay_rate:.6f} 1/s), rounded to four digits; worst-case decay rate "
        f"{design.decay_rate:.6f} 1/s, {1 - design.decay_rate / design.best_decay_rate:.2%} "
        f"below that and {1 - design.decay_rate / peak.decay_rate:.2%} below the maximum "
        f"{peak.decay_rate:.6f} 1/s (below). These gains and the PD's 1 ms period are "
        "mt_gym's choices: the paper's gain table is missing from its text",
        f"- Preset `SwitchedTanhPD.from_preset(\"p26\")`: kp = {p26_pd.kp:g} 1/m, "
        f"kv = {p26_pd.kv:g} s/m, the gains the P of eq. (26) points to (below); worst-case "
        f"decay rate {r.p26_decay:.4f} 1/s, largest stable ZOH period "
        f"{p26_h * 1e3:.3f} ms",
        f"- kp alone (kv = {gains.kv:g} s/m fixed): A1, A2 are Hurwitz for every kp in "
        f"(0, {r.kp_limit:.6g}) 1/m and for no larger kp (Routh–Hurwitz on the difference "
        "block's polynomial, `hurwitz_kp_limit`; at kp = 0 the position is a pole at 0); "
        + (f"the root locus, swept over [{r.loci[0].values[0]:.3g}, "
           f"{r.loci[0].values[-1]:.3g}] 1/m, is Hurwitz from its first value to "
           f"{kp_int[1]:.3g} 1/m, the last swept value below the limit" if kp_int else
           "the swept root locus is never Hurwitz"),
        "",
        "## The best decay rate is a maximum",
        f"- The worst-case decay rate α of A1, A2 has the maximum **{peak.decay_rate:.6f} 1/s** "
        f"over all gains, attained at kp = {peak.gains.kp:.5g} 1/m, kv = "
        f"{peak.gains.kv:.7f} s/m (`maximise_decay_rate`). A1 and A2 share one difference "
        "block, whose characteristic polynomial λ⁴ + a3 λ³ + a2 λ² + a1 λ + a0 has a3, a2 "
        "fixed by the plant; every root has real part ≤ −α only if p(μ − α) is Hurwitz, so its "
        "μ² coefficient 6α² − 3a3α + a2 must be positive, and the smaller root of "
        f"6α² − 3a3α + a2 = 0 is {peak.decay_rate:.6f} 1/s. At those gains the three slow "
        f"poles are one triple root (their sum {peak.slow_pole_sum:.6f} 1/s, −3 × the "
        "maximum).",
        "- Above that kp the ridge α*(kp) = max over kv of α is flat (a real pole and a "
        "complex pair of one real part, which falls slowly as the pair's imaginary part grows: "
        + "; ".join(f"α = {rate:.6f} 1/s at kp = {g.kp:.3g}" for g, rate in r.ridge)
        + ", `ridge_point`); below it the ridge collapses. α falls to 0 as kp → 0, because "
        "α³ ≤ |λ1 λ2 λ3| ∝ kp: "
        + "; ".join(f"α*({k:.0e}) = {rate:.4f} 1/s (|λ1λ2λ3|^(1/3) = {p ** (1 / 3):.4f})"
                    for k, rate, p in zip(peak.kp_probe[:-1], peak.ridge_rate[:-1],
                                          peak.slow_pole_product[:-1], strict=True)),
        "- The maximum is no design: its position loop has almost no stiffness. A constant "
        f"1 mN force on the mass holds it {r.compliance[0] * 1e-3:.3g} m off target in the "
        f"linearisation at the maximum, {r.compliance[1]:.3g} mm at the default gains "
        "(`position_compliance`).",
        f"- The three slow poles sum to {r.slow_pole_sum:.4f} 1/s at the default gains.",
        "",
        "## Eigenvalues of eq. (22) [1/s]",
        f"- A1: {_fmt_eigs(A1)}",
        f"- A2: {_fmt_eigs(A2)}",
        f"- Hurwitz: {r.hurwitz}; worst-case decay rate {r.decay:.4f} 1/s",
        "",
        "## Common Lyapunov function V = xᵀPx (LMI, cvxpy/Clarabel, balanced states)",
        f"- verified: **{cert.verified}** (solver said: {cert.solver_status}; not relied on)",
        f"- The interior-point solver's answer moves with rounding, so with the CPU: the "
        f"numbers below are printed to the digits shared by this solve and {len(resolves)} "
        f"more with A1, A2 perturbed at {RESOLVE_PERTURBATION:.0e} relative (… marks where "
        "they part; ? an entry that shares not even its first digit). Every solve is verified: "
        + str(all(c.verified for c in resolves)) + ".",
        f"- λmin(P̃)/λmax(P̃) = {shared([c.p_min_eig for c in solves])}; λmax(Q̃i)/‖Q̃i‖ = "
        + ", ".join(shared([c.lmi_max_eig[i] for c in solves])
                    for i in range(len(cert.lmi_max_eig)))
        + " (negative in every solve: "
        + str(all(max(c.lmi_max_eig) < 0 for c in solves))
        + f"); certified decay rate V̇ ≤ -2γV with γ = "
        f"{shared([c.certified_decay_rate for c in solves])} 1/s; tolerance {cert.tolerance:.1e}",
        f"- scaling D = {np.array2string(cert.scale, precision=4)}",
        "",
        "P (physical coordinates):",
        "",
        _shared_matrix_md([c.P for c in solves]),
        "",
        "### The largest certified decay rate",
        f"- Bisecting the LMI's decay (`max_certified_decay`): V̇ ≤ −2γV is certified for "
        f"**γ = {best_cert.certified_decay_rate:.5f} 1/s** (verified: {best_cert.verified}), "
        f"{best_cert.certified_decay_rate / r.decay:.4f} of the worst-case decay "
        f"rate {r.decay:.5f} 1/s; no quadratic V can certify more than that rate. "
        "The γ above, asked at half the rate, is valid but far from the best.",
        "- Why it reaches the decay rate: in the coordinates (x̃1, x2, F1−F2, a1−a2, F1+F2, "
        "a1+a2) A1 and A2 share the difference block (max |Δ| = "
        f"{np.abs(Z1[:4, :4] - Z2[:4, :4]).max():.1e}; u1 − u2 = μ PD in both regions), the sums "
        "do not feed the differences (max entry "
        f"{max(np.abs(Z1[:4, 4:]).max(), np.abs(Z2[:4, 4:]).max()):.1e}) "
        "and decay on their own (eigenvalues "
        + ", ".join(f"{e:.6g}" for e in np.sort(np.linalg.eigvals(Z1[4:, 4:]).real))
        + " 1/s). So (22) is one LTI system with a stable add-on, and "
        "V = zᵀP_z z + ε σᵀP_σ σ certifies every γ below its decay rate as ε → 0; the LMI stops "
        "short of the rate only because P becomes singular there.",
        "",
        "### The damaged P of eq. (26)",
    ]
    for sign, c in paper.items():
        lines.append(
            f"- reading P36 sign {'-' if sign < 0 else '+'}, P55 = 0.82876: certifies the default "
            f"gains: **{c.verified}** (λmin(P̃)/λmax = {c.p_min_eig:.3e}, λmax(Q̃i)/‖Q̃i‖ = "
            + ", ".join(f"{v:.3e}" for v in c.lmi_max_eig) + ")")
    default_violation = r.default_violation
    settled = ", ".join(f"{run.dt * 1e3:g}" for run in past
                        if np.all(np.isfinite(run.tail_amplitude))
                        and np.ptp(run.tail_amplitude) < 0.01 * run.tail_amplitude.max())
    lines += [
        "- The actuators' mirror symmetry forces P36 = P45 = −0.24376e-3/2 and P55 = P66 = "
        "0.82876; with them P is positive definite (eigenvalues "
        + ", ".join(f"{e:.3g}" for e in p26.p_eigenvalues) + ").",
        "- Its Lyapunov condition is linear in (kp, kv), so λ(kp, kv) = max_i λmax(A_iᵀP + PA_i) "
        "is convex (`paper_p_gains`). Its minimum is "
        f"**{p26.least_violation:+.3e}** > 0: no gains satisfy it exactly. It comes closest "
        f"(within {BAND_FACTOR:g}× of that minimum) on a narrow band: kv = "
        f"{p26.kv_band[0]:.5f} to {p26.kv_band[1]:.5f} s/m, kp = {p26.kp_band[0]:.2e} to "
        f"{p26.kp_band[1]:.2e} 1/m; at its centre kp = {p26.gains.kp:.4g}, kv = "
        f"{p26.gains.kv:.5f}, λ = {p26.violation:+.3e} (relative to ‖A_iᵀP + PA_i‖: "
        f"{p26.relative:+.3e}). At the default gains λ = {default_violation:+.3e} (relative "
        f"{r.default_violation_relative:+.3e}), "
        f"{default_violation / p26.least_violation:.3g} times farther.",
        f"- The preset `p26` (kp = {p26_pd.kp:g}, kv = {p26_pd.kv:g}, the centre rounded to four "
        f"digits) has λ = {r.preset_violation:+.3e}; it is probably near "
        "the paper's lost gains, and the benchmark runs it beside the default design.",
        "",
        "## Sampled-data limit (zero-order hold)",
        f"- largest stable control period: **{h_max * 1e3:.3f} ms**",
        f"- spectral radius at the PD's declared control_dt = {pd.control_dt * 1e3:g} ms: "
        f"{rho_ctrl:.8f} (decay rate {-np.log(rho_ctrl) / pd.control_dt:.4f} 1/s)",
        "- Past the limit the loop oscillates before it diverges (the PD on eq. (14) through the "
        "exact ZOH step, `past_the_limit`): just above the limit it stays bounded"
        + (f", and at {settled} ms it settles onto the same oscillation (within 1 %) from both "
           "starts" if settled else " (these runs are too short to settle)")
        + ", so a finite simulation from 5 cm can look stable there; only at longer periods "
        "does it leave the feasible range:",
        "",
        "| period [ms] | simulated [s] | from x̃1(0) [mm] | leaves the feasible range after [s] "
        "| max \\|x̃1\\| over the last tenth [mm] |",
        "|---|---|---|---|---|",
    ]
    for run in past:
        for e0, t_exit, amp in zip(run.initial_errors, run.exit_time, run.tail_amplitude,
                                   strict=True):
            lines.append(f"| {run.dt * 1e3:g} | {run.t_final:g} | {e0 * 1e3:g} | "
                         f"{'never' if np.isinf(t_exit) else f'{t_exit:.2f}'} | "
                         f"{'—' if np.isnan(amp) else f'{amp * 1e3:.3g}'} |")
    lines += [
        "",
        "## Lengths read in centimetres (`centimetre_reading`)",
        "- Read literally (L0M, LsT in cm) the tendons are 100× stiffer and **no PD gains "
        "stabilise (22)**: the closed-loop characteristic polynomial of the difference block has "
        f"the gain-free coefficient {cm.negative_gain_free:.3e} (of λ²; {cm.metre_coefficient:.4g} "
        "read in metres), and a polynomial with a negative coefficient has a root in the right "
        "half-plane whatever kp, kv.",
        f"- The reduced 4-state model (x̃1, x2, F1−F2, a1−a2) with input u1 − u2 is nonetheless "
        f"controllable (controllability rank {cm.controllability_rank}; smallest/largest singular "
        f"value {cm.controllability_sv_ratio:.1e} after balancing), so full-state feedback can "
        f"stabilise it: a placed gain gives closed-loop poles "
        + ", ".join(f"{p.real:.4g}" for p in cm.placed_poles)
        + f" 1/s (asked: {', '.join(f'{p:g}' for p in PLACED_POLES)}). Hence the package reads "
        "the lengths in metres, where the paper's PD procedure works.",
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
        f"{sim['inside_monotone']}, V(T)/V(0) below "
        f"{_decade(max(sim['inside_ratio']))} (its digits follow the solver's P, above)",
    ]
    if "outside_initial_rate" in sim:
        lines.append(
            f"- from 1.1 × a state where V̇ ≥ 0: V̇/V(0) = {sim['outside_initial_rate']:.3g} "
            f"1/s, V(T)/V(0) below {_decade(sim['outside_ratio'])} (the estimate is "
            "conservative)")
    lines += ["", "## Figures", ""] + [f"![{f}]({f})" for f in figs]
    return "\n".join(lines) + "\n"


def readme_block(r: Reproduction, rel: str, figs: list[str]) -> str:
    """The README's reproduce block, linking the report and ``figs`` under the folder ``rel``
    (relative to the README)."""
    quick, gains, peak, best_cert, p26, p26_pd = (r.quick, r.gains, r.peak, r.best_cert, r.p26,
                                                  r.p26_pd)
    h_max, nl, lin, roa = r.h_max, r.nl, r.lin, r.roa
    block = [
        "## Reproducing the paper",
        "",
        f"`mt-gym reproduce{' --quick' if quick else ''} --out-dir results/paper --overwrite "
        "--update-readme README.md` regenerates this section, the "
        f"figures and [the full report]({rel}/report.md).",
        "",
        f"- default gains kp = {gains.kp:g} 1/m, kv = {gains.kv:g} s/m, μ1 = μ2 = 1; "
        f"worst-case decay rate of A1, A2: {r.decay:.4f} 1/s",
        f"- worst-case decay rate maximum over all gains: {peak.decay_rate:.5f} 1/s (not a "
        "limit as kp → 0, where it falls to 0)",
        f"- common Lyapunov function verified: {best_cert.verified}, certified decay up to "
        f"γ = {best_cert.certified_decay_rate:.4f} 1/s (the decay rate is the supremum); the "
        f"P of eq. (26) certifies no gains (least violation {p26.least_violation:+.2e}), "
        f"closest near kp = {p26_pd.kp:g}, kv = {p26_pd.kv:g} (preset `p26`)",
        f"- largest stable ZOH control period: {h_max * 1e3:.3f} ms; above it the loop "
        "settles onto a bounded oscillation and leaves the feasible range only at longer "
        "periods (see the report)",
        f"- from x̃1(0) = 5 cm: settling to 1 mm in {nl.settling_time():.2f} s along (18), "
        f"{lin.settling_time():.2f} s along (22); ISE {nl.ise():.3e} m² s",
        f"- region of attraction estimate: V ≤ {roa.level:.4g} (|x̃1| ≤ "
        f"{roa.max_error * 100:.3g} cm)",
        "",
    ] + [f"![{f}]({rel}/{f})" for f in figs]
    return "\n".join(block)
