"""The robustness benchmark (``mt-gym robustness``): the benchmark's controllers under plant
mismatch, imperfect sensing, a push and a moving target.

Every controller of :mod:`mt_gym.benchmark.run` except the optimal bound and the PDs at 10 ms
and with the P (26) gains (``pd-1ms``, ``lqr``, ``ppo-{seed}``, ``sac-{seed}``),
the switched LQR given what a condition adds (``lqr-delay``:
:class:`~mt_gym.controllers.DelayCompensatedLQR` over the condition's ``observation_delay``,
the plain LQR where there is none; ``lqr-track``:
:class:`~mt_gym.controllers.TrackingLQR`, the plain LQR where there is no reference;
``lqr-track-accel``: :class:`~mt_gym.controllers.AccelerationTrackingLQR`, the same with the
reference's acceleration fed forward as well; ``lqr-track-jerk``:
:class:`~mt_gym.controllers.JerkTrackingLQR`, with its acceleration and jerk;
``lqr-track-act``: that one behind :class:`~mt_gym.controllers.ActivationCompensated`, the
compensated LQR where there is no reference), and the
agents trained on the randomised plant (``ppo-rand-{seed}``, ``sac-rand-{seed}``, from
``{agents_dir}/{algo}/AgonistAntagonistRandomized-v0_{seed}/``) runs from every benchmark case
under each condition below: ``gym.make("AgonistAntagonist-v0", **env_kwargs)`` at the
controller's own control period (PD 1 ms, LQR 10 ms, an agent its config's ``control_dt``),
horizon 3 s, ``max_episode_steps = horizon / dt``, through :func:`mt_gym.evaluation.rollout`
(:func:`mt_gym.benchmark.episodes.run_policy`), scored by :class:`mt_gym.cost.BenchmarkCost` and
:func:`mt_gym.benchmark.metrics.episode_metrics` (success: not terminated and ``|x̃1| < 1 mm`` over the
last 0.5 s).

=============  ==================================================================================
condition      env kwargs (``gym.make`` keywords); what changes
=============  ==================================================================================
``nominal``    ``{}``: the benchmark's task
``mass-x2``    ``randomization=ParameterRandomization.mismatch(mass=2.0)``: ``M`` = 7.6 kg, not 3.8
``f0m1-x0.5``  ``randomization=ParameterRandomization.mismatch(max_isometric_force=0.5,
               muscles=(1,))``: ``F0M`` of muscle 1 halved (a weak agonist, an asymmetric pair)
``f0m-x0.5``   ``randomization=ParameterRandomization.mismatch(max_isometric_force=0.5)``:
               ``F0M`` of both muscles halved
``tau-x1.5``   ``randomization=ParameterRandomization.mismatch(activation_time=1.5,
               deactivation_time=1.5)``: ``τact``, ``τdact`` x 1.5 (slower activation)
``noise``      ``observation_noise=0.003``: N(0, σ²) per sample on each of the six sensors, in
               observation units (0.4 mm, 3 mm/s, 0.3 N, 0.003 of activation)
``delay``      ``observation_delay=1``: observations one control period old (1 ms for the PD,
               10 ms for the others)
``push``       ``disturbance=Disturbance("impulse", magnitude=0.5, start=1.5)``: a 0.5 N s push
               at 1.5 s, ``x2`` jumps by 0.13 m/s (1 s left to settle before the success window)
``tracking``   ``reference=SineReference(amplitude=0.02, frequency=0.25)``: the target moves,
               ``xd + 0.02 sin(π t / 2)`` m; ``x̃1``, ``J`` and success are relative to it
=============  ==================================================================================

Conditions combine: names joined by ``+`` (``--conditions tracking+f0m1-x0.5``) run the union of
their env kwargs, after the table's own, where no two set the same keyword (two mismatches are
two ``randomization`` values: refused). The README's table runs the table's conditions only.

The mismatches change the plant, not the observation scaling (which stays the nominal one the
controllers were designed or trained on). Under ``tracking`` the observation has 8 entries; the
analytic controllers but the trackers, and the agents trained without the reference, get its 6
base ones through :class:`BaseObservation` (they are blind to the reference's own entries, but
``x̃1`` is measured from the moving target); the trackers (``lqr-track``, ``lqr-track-accel``,
``lqr-track-jerk``, ``lqr-track-act``) see all 8 and feed the reference forward, and the agents
trained with the reference observed see all 8.

Reproducibility: the reset of case ``k`` (its index in the case list) is seeded with ``k`` under
every condition and for every controller, so the noisy condition draws the same noise stream for
a case whatever runs before it (and the first ``N`` cases of ``--max-cases N`` give the first
``N`` rows of the full run).

Modules: :mod:`.conditions` (the table below, the families), :mod:`.config` (the settings and the
records), :mod:`.run` (running and caching), :mod:`.report` (statistics and outputs; it never
imports the runner). Agents come in through the hook of :func:`run_robustness`.

Outputs in ``out_dir`` (each written atomically): ``robustness.csv`` (one row per controller x
condition x case), ``robustness.md`` and ``summary.json`` (success rate and mean ``J`` per
controller and condition, and per family: the mean over seeds), ``robustness.png`` (heatmaps
of both), and the README block between ``<!-- robustness:start -->`` and
``<!-- robustness:end -->``. Each (controller, condition) result is also written to
``{out_dir}/cache/{controller}__{condition}.json`` as soon as it is done; ``--resume`` reuses
those whose key (controller and its parameters or model files, condition, control period, cases,
episode seeds, cost) matches, and recomputes the rest.
"""

from .conditions import CONDITIONS, Condition
from .config import RobustnessConfig
from .run import run_robustness

__all__ = ["CONDITIONS", "Condition", "RobustnessConfig", "run_robustness"]
