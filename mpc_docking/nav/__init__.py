"""Navigation: what the controller is told of both bodies (:mod:`~.estimate`) and the
estimators of the target's motion.  The truth navigator (perfect, or with white noise)
is :mod:`mpc_docking.sim.navigation`, beside the plant seam it reads."""
