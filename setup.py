"""Packaging that ``pyproject.toml`` cannot state: everything else is there.

Sections (kept apart so that each can be merged on its own):

* packages: ``mt_gym*`` plus the repository's top-level ``agents/`` folder installed as the
  package ``mt_gym.agents`` (hyperparameter files, sweep files, the shipped agents), so that
  the commands find them with ``importlib.resources`` wherever the wheel is installed.
  ``[tool.setuptools.packages.find]`` cannot be combined with a ``package_dir`` mapping, hence
  this file.
"""

from setuptools import find_packages, setup

# -- packages ------------------------------------------------------------------------------------
PACKAGES = [*find_packages(include=["mt_gym*"]), "mt_gym.agents"]
PACKAGE_DIR = {"mt_gym.agents": "agents"}

setup(packages=PACKAGES, package_dir=PACKAGE_DIR)
