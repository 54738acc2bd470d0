"""``python -m mt_gym.cli``: the ``mt-gym`` command."""

from . import main

__all__: list[str] = []  # run, not imported

raise SystemExit(main())
