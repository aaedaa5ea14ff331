"""``python -m swarm``: see :mod:`swarm.cli`."""

from swarm.cli import main

raise SystemExit(main())
