"""``python -m mpc_docking``: the ``mpc-docking`` command line."""

from mpc_docking.cli import main

raise SystemExit(main())
