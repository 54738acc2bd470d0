"""Packaging that ``pyproject.toml`` cannot state: everything else is there.

Sections (kept apart so that each can change on its own):

* packages: ``mt_gym*`` plus the repository's top-level ``agents/`` folder installed as the
  package ``mt_gym.agents`` (hyperparameter files, sweep files, the shipped agents), so that
  the commands find them with ``importlib.resources`` wherever the wheel is installed.
  ``[tool.setuptools.packages.find]`` cannot be combined with a ``package_dir`` mapping, hence
  the list here.
* the compiled kernel: ``mt_gym.plant._kernel`` (C, see ``mt_gym/plant/_kernel.c``) is
  optional: where no C compiler is found or the build fails, the install goes on without it and
  mt_gym uses its numpy step (and says so once, when the first env is made). It is built for
  several x86-64 instruction sets at once (``target_clones``, picked at load time), so the built
  file is portable: never ``-march=native``. Its helper threads are POSIX threads
  (``-pthread``), not OpenMP: see the pool in ``_kernel.c`` for why.
"""

import sys

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

# -- packages ------------------------------------------------------------------------------------
PACKAGES = [*find_packages(include=["mt_gym*"]), "mt_gym.agents"]
PACKAGE_DIR = {"mt_gym.agents": "agents"}

# -- the compiled kernel -------------------------------------------------------------------------
# IEEE arithmetic as written: no fast-math, no FMA contraction, so a column gives the same bits
# in any batch and on any instruction set (the vector env reproduces the single env).
_FLAGS = ["-O3", "-std=c11", "-ffp-contract=off", "-fno-math-errno", "-fno-trapping-math"]
_THREADS = ["-pthread"]


class _BuildKernel(build_ext):
    """Build with threads, else without them; a failure leaves the numpy step (optional=True)."""

    def build_extension(self, ext: Extension) -> None:
        try:
            super().build_extension(ext)
        except Exception:  # noqa: BLE001 (any compiler failure: retry without threads)
            if _THREADS[0] not in ext.extra_compile_args:
                raise
            ext.extra_compile_args = [f for f in ext.extra_compile_args if f not in _THREADS]
            ext.extra_link_args = [f for f in ext.extra_link_args if f not in _THREADS]
            super().build_extension(ext)


KERNEL = Extension(
    "mt_gym.plant._kernel",
    sources=["mt_gym/plant/_kernel.c"],
    depends=["mt_gym/plant/_kernel_core.h"],
    libraries=[] if sys.platform == "win32" else ["m"],  # sin and cos (the reference's)
    extra_compile_args=_FLAGS + _THREADS,
    extra_link_args=_THREADS,
    optional=True,
)

setup(packages=PACKAGES, package_dir=PACKAGE_DIR, ext_modules=[KERNEL],
      cmdclass={"build_ext": _BuildKernel})
