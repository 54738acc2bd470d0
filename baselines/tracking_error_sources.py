"""Where the analytic trackers' error comes from: the tracking LQRs, and variants of them told
more, on the robustness benchmark's held-out sine.

Median RMS of ``x̃1`` over the last second of the ``tracking`` condition
(:data:`mt_gym.benchmark.robustness.conditions.CONDITIONS`), on the first ``--cases`` held-out
cases, for:

* ``accel``: :class:`~mt_gym.controllers.AccelerationTrackingLQR` (the acceleration from the
  last two observed rates, half a period old);
* ``accel, exact acceleration``: the same, told the sine's acceleration ``-ω² r``;
* ``accel, three rates``: the same, the acceleration from the last three rates at the current
  step, ``(3ṙ_k - 4ṙ_{k-1} + ṙ_{k-2}) / 2h``;
* ``sine exosystem``: ``TrackingLQR(frequency=0.25)``, told the sine's frequency;
* ``jerk``: :class:`~mt_gym.controllers.JerkTrackingLQR`;
* ``jerk, activation compensated``: it behind :class:`~mt_gym.controllers.ActivationCompensated`.

Then, on all the benchmark's cases (:func:`mt_gym.benchmark.cases.benchmark_cases`), the mean J
of the switched LQR and of the LQR behind :class:`ActivationCompensated`, and on how many cases
the compensated one is lower::

    python baselines/tracking_error_sources.py

About 15 s on one core. Nothing is written.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from mt_gym.benchmark.cases import benchmark_cases, first_cases
from mt_gym.benchmark.episodes import run_policy
from mt_gym.benchmark.robustness.conditions import CONDITIONS
from mt_gym.cli.args import parse_dataclass
from mt_gym.controllers import (
    AccelerationTrackingLQR,
    ActivationCompensated,
    JerkTrackingLQR,
    SwitchedLQR,
    TrackingLQR,
)
from mt_gym.controllers.tracking import observed_reference
from mt_gym.cost import BenchmarkCost

#: The tracking condition's sine frequency [Hz].
FREQUENCY = CONDITIONS["tracking"].env_kwargs["reference"].frequency


@dataclass
class Args:
    cases: int = 20
    """held-out cases of the tracking comparison (the robustness benchmark's first ones)"""


class _ExactAcceleration(AccelerationTrackingLQR):
    """Told the sine's acceleration, ``r̈ = -ω² r``."""

    def reference(self, observations, scale):
        v = observed_reference(observations, scale)
        return np.column_stack((v, -(2 * math.pi * FREQUENCY) ** 2 * v[:, 0]))


class _ThreeRates(JerkTrackingLQR):
    """The parabola design, the acceleration from the last three rates at the current step."""

    def design_exosystem(self):
        return AccelerationTrackingLQR(lqr=self.lqr).design_exosystem()

    def reference(self, observations, scale):
        v = JerkTrackingLQR.reference(self, observations, scale)
        return v[:, :3]


def _median_rms_mm(policy, cases) -> float:
    run = run_policy("tracker", "tracker", policy, policy.control_dt, cases, BenchmarkCost(),
                     env_kwargs=CONDITIONS["tracking"].env_kwargs, keep_trajectories=False,
                     episode_seeds=list(range(len(cases))))
    return 1e3 * float(np.median([r["rms_final"] for r in run.rows]))


def main(args: Args) -> dict[str, float]:
    lqr = SwitchedLQR()
    cases = first_cases(max_cases=args.cases)
    trackers = {
        "accel": AccelerationTrackingLQR(lqr=lqr),
        "accel, exact acceleration": _ExactAcceleration(lqr=lqr),
        "accel, three rates": _ThreeRates(lqr=lqr),
        "sine exosystem": TrackingLQR(frequency=FREQUENCY, lqr=lqr),
        "jerk": JerkTrackingLQR(lqr=lqr),
        "jerk, activation compensated": ActivationCompensated(JerkTrackingLQR(lqr=lqr)),
    }
    out = {}
    print(f"tracking, median RMS over the last second, {len(cases)} held-out cases:")
    for name, policy in trackers.items():
        out[name] = _median_rms_mm(policy, cases)
        print(f"  {name:30s} {out[name]:.3g} mm")
    regulation = benchmark_cases()
    J = {}
    for name, policy in (("lqr", lqr), ("lqr, activation compensated",
                                        ActivationCompensated(lqr))):
        run = run_policy(name, name, policy, lqr.control_dt, regulation, BenchmarkCost())
        J[name] = np.array([r["J"] for r in run.rows])
        out[f"mean J {name}"] = float(J[name].mean())
    lower = int((J["lqr, activation compensated"] < J["lqr"]).sum())
    out["compensated lower on"] = lower
    print(f"regulation, {len(regulation)} benchmark cases: mean J {J['lqr'].mean():.5f} (LQR), "
          f"{J['lqr, activation compensated'].mean():.5f} (compensated), which is lower on "
          f"{lower} of {len(regulation)}")
    return out


if __name__ == "__main__":
    main(parse_dataclass(Args, None, description=__doc__.splitlines()[0]))
