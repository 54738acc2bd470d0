"""``python -m mt_gym.cli``: the ``mt-gym`` command."""

from . import main

raise SystemExit(main())
