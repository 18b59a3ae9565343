"""What every layer shares and no physics needs: atomic output files and the run log's
columns (:mod:`~mpc_docking.util.io`), progress events and their display
(:mod:`~mpc_docking.util.progress`), and the provenance of a result: version, git commit,
process age (:mod:`~mpc_docking.util.provenance`)."""
