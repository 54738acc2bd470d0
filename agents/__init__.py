"""The shipped agents, hyperparameter files and sweep files of mt_gym (package data ``mt_gym.agents``)."""
