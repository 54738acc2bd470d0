"""The benchmark: held-out cases, per-episode metrics, every controller (the paper's tanh-PD law
with mt_gym's gains, the
switched LQR, trained agents, the optimal-control reference J*: the best local optimum IPOPT
finds, not a proven global minimum) run over the cases and scored by one cost, and the report;
the robustness benchmark is :mod:`mt_gym.benchmark.robustness`.

It needs neither torch nor stable-baselines3: trained agents come in through the hook of
:mod:`mt_gym.benchmark.learned` (``mt-gym benchmark`` loads them with
:func:`mt_gym.rl.loading.load_agents`). Scoring a policy against the PD::

    from mt_gym.benchmark import benchmark_cases, run_policy
    from mt_gym import BenchmarkCost, SwitchedTanhPD

    cases, cost = benchmark_cases(), BenchmarkCost()
    run = run_policy("mine", "mine", my_policy, 0.01, cases, cost)
    pd = run_policy("pd-1ms", "pd-1ms", SwitchedTanhPD(), 1e-3, cases, cost)

Modules
-------
cases       the held-out benchmark cases and the training validation states
metrics     per-episode metrics in physical units
episodes    running a policy, or J*, over cases (:class:`ControllerRun`)
analytic    the analytic controllers (PD, LQR) the agents are scored against
learned     the hook through which learned controllers (trained agents) enter
config      :class:`BenchmarkConfig`
run         :func:`run_benchmark`
report      csv, markdown, json, plots and README blocks (never imports the runner)
paper_case  the paper's case side by side (``mt-gym demo``)
animation   episodes animated side by side (a GIF)
tables      the one number formatter of the tables
intervals   the families over their seeds: IQM, bootstrap intervals, profiles
robustness  the controllers under plant mismatch, noise, delay, a push and a moving target
certify     the stability certificate of each controller, as a table and a figure
"""

from .cases import BenchmarkCase, benchmark_cases, validation_states
from .config import BenchmarkConfig
from .episodes import ControllerRun, run_optimal, run_policy
from .metrics import episode_metrics
from .run import run_benchmark

__all__ = ["BenchmarkCase", "BenchmarkConfig", "ControllerRun", "benchmark_cases",
           "episode_metrics", "run_benchmark", "run_optimal", "run_policy", "validation_states"]
