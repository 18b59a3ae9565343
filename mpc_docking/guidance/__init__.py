"""Guidance: the 6-DOF docking model and its convexification (:mod:`~.docking`, its compiled
docking conditions in :mod:`~.docking_kernels`), the open-loop planner with its free-final-
time search (:mod:`~.planner`), the synchronized multi-start (:mod:`~.synchronized`), the
3-DOF rendezvous of the second seed (:mod:`~.rendezvous`), the re-simulation that verifies a
plan (:mod:`~.verify`), the CasADi/IPOPT cross-check (:mod:`~.nlp`) and a plan's figures
(:mod:`~.plan_summary`).  Above the optimization layer (:mod:`mpc_docking.opt`), below the
controllers that fly these plans (:mod:`mpc_docking.control`)."""
