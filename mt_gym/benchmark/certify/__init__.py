"""``mt-gym certify``: the stability certificate of every controller, as a table and a figure.

Certifies (:func:`mt_gym.analysis.certificate.certify`, one code path for all) the controllers of
the robustness benchmark (:func:`mt_gym.benchmark.robustness.run.controller_specs`): the
paper's tanh-PD law with mt_gym's gains at its 1 ms period, the switched LQR (not its
delay-compensated and tracking
variants, which on the nominal plant are the LQR itself) and the trained agents given through
the hook of :func:`run_certify` (``mt-gym certify`` loads those of ``{agents_dir}/{algo}/{env}_{seed}/``,
trained on the plain and on the randomised plant, with
:func:`mt_gym.rl.loading.robustness_agents`). An agent's policy gradient comes from the agent
itself where it supplies one (its ``signed_excitation_gradient``, torch autograd for a
:class:`~mt_gym.rl.loading.TrainedAgent`), else from central differences (the residual and
tracking agents, the PD, the LQR); this module imports neither torch nor SB3. Only the
linearisation about each controller's own equilibrium is proved; the table's status says
whether the Monte-Carlo region holds any rest start. Next to
each certificate it puts the benchmark's success rate and mean J on the nominal plant, read
from ``{benchmark_dir}/summary.json`` or, for controllers the benchmark does not run (the
randomised agents), from the ``nominal`` condition of ``{robustness_dir}/summary.json`` (the
same 60 cases); nothing is re-typed.

Every controller is certified on the nominal plant (the randomised agents too). Outputs in
``out_dir`` (each written atomically): ``certify.md`` (the table and what is proved and what is
only estimated), ``certify.png`` and ``summary.json``. Existing outputs are replaced only with
``overwrite``; the README block between ``<!-- certify:start -->`` and ``<!-- certify:end -->``
is written only when ``update_readme`` names the file.

Modules: :mod:`.config` (the settings), :mod:`.run` (certifying, :func:`run_certify`),
:mod:`.report` (the table, the figure and the README block from the rows; it never imports the
runner, and ``--report-only`` rewrites them from ``summary.json``).
"""

from .config import CertifyConfig
from .run import certify_controllers, run_certify

__all__ = ["CertifyConfig", "certify_controllers", "run_certify"]
