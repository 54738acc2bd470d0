"""Bring agent folders to rl-baselines3-zoo's exact layout (:mod:`mt_gym.rl.zoo`), re-runnably.

For every agent folder ``{root}/{algo}/{env_id}_{seed}/`` under the given roots (or a single
agent folder), :func:`mt_gym.rl.zoo.convert_agent_folder` moves mt_gym's training record from
the older ``config.yml`` to ``mt_gym.yml``, writes the zoo's ``config.yml``, ``args.yml`` and
``command.txt`` from it, and adds ``vecnormalize.npz`` (the statistics as plain arrays) next to
the zoo's ``vecnormalize.pkl``. Folders already in the layout are left as they are, so running
it twice changes nothing. Writing the ``.npz`` unpickles the ``.pkl``: run it only on agents you
trust (your own training output, the shipped agents).

Examples::

    python baselines/zoo_export.py agents              # the shipped agents, every env id
    python baselines/zoo_export.py my_agents/ppo/AgonistAntagonist-v0_4
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from mt_gym.ids import ENV_IDS
from mt_gym.rl.zoo import ALGOS, agent_files, convert_agent_folder


def agent_folders(path: Path) -> list[tuple[Path, str]]:
    """``(folder, env_id)`` of the agent folders at or under ``path``."""
    env_id = path.name.rsplit("_", 1)[0]
    if env_id in ENV_IDS and agent_files(path, env_id)["model"].is_file():
        return [(path, env_id)]
    found = []
    for algo in ALGOS:
        for env_id in ENV_IDS:
            for folder in sorted(Path(path, algo).glob(f"{env_id}_*")):
                if agent_files(folder, env_id)["model"].is_file():
                    found.append((folder, env_id))
    return found


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=(__doc__ or "").split("\n\n")[0])
    parser.add_argument("paths", nargs="+", type=Path,
                        help="agents roots ({root}/{algo}/{env}_{seed}) or agent folders")
    args = parser.parse_args(argv)
    for path in args.paths:
        folders = agent_folders(path)
        if not folders:
            parser.error(f"{path}: no agent folder found")
        for folder, env_id in folders:
            changed = convert_agent_folder(folder, env_id)
            print(f"{folder}: {'converted' if changed else 'already in the zoo layout'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main(sys.argv[1:]))
