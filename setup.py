"""Packaging that ``pyproject.toml`` cannot state: everything else is there.

Sections (kept apart so that each can change on its own):

* packages: ``mt_gym*`` plus the repository's top-level ``agents/`` folder installed as the
  package ``mt_gym.agents`` (hyperparameter files, sweep files, the shipped agents), so that
  the commands find them with ``importlib.resources`` wherever the wheel is installed.
  ``[tool.setuptools.packages.find]`` cannot be combined with a ``package_dir`` mapping, hence
  the list here.
* the compiled kernels, each optional: where no C compiler is found or a build fails, the
  install goes on without it and mt_gym uses its numpy step (and says so once, when the first
  env is made). ``mt_gym.plant._kernel`` (``mt_gym/plant/_kernel.c``) advances the plant only;
  ``mt_gym.envs._task_kernel`` (``mt_gym/envs/_kernel/task.c``) is the envs' step, the task on
  the plant's exact step; ``mt_gym._speed_loop`` (``mt_gym/_speed_loop.c``) is the speed ceiling
  that ``mt-gym bench-env`` times, and nothing else uses it. Each is built for several x86-64
  instruction sets at once (``target_clones``, picked at load time), so the built file is
  portable: never ``-march=native``.
"""

import sys

from setuptools import Extension, find_packages, setup

# -- packages ------------------------------------------------------------------------------------
PACKAGES = [*find_packages(include=["mt_gym*"]), "mt_gym.agents"]
PACKAGE_DIR = {"mt_gym.agents": "agents"}

# -- the compiled kernels -----------------------------------------------------------------------
# IEEE arithmetic as written: no fast-math, no FMA contraction, so a column gives the same bits
# in any batch and on any instruction set (the vector env reproduces the single env).
_FLAGS = ["-O3", "-std=c11", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math"]
_LIBM = [] if sys.platform == "win32" else ["m"]
_PLANT = ["mt_gym/plant/_kernel_core.h", "mt_gym/plant/_kernel_args.h"]
_TASK = [*_PLANT, "mt_gym/envs/_kernel/task_core.h"]

KERNELS = [
    Extension("mt_gym.plant._kernel", sources=["mt_gym/plant/_kernel.c"], depends=_PLANT,
              extra_compile_args=_FLAGS, optional=True),
    Extension("mt_gym.envs._task_kernel", sources=["mt_gym/envs/_kernel/task.c"], depends=_TASK,
              libraries=_LIBM, extra_compile_args=_FLAGS, optional=True),
    Extension("mt_gym._speed_loop", sources=["mt_gym/_speed_loop.c"], depends=_TASK,
              include_dirs=["mt_gym"], extra_compile_args=_FLAGS, optional=True),
]

setup(packages=PACKAGES, package_dir=PACKAGE_DIR, ext_modules=KERNELS)
