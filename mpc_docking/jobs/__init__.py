"""The jobs: one module per ``mpc-docking`` verb that computes something, what the command
line (:mod:`mpc_docking.cli`) and the Python API (:mod:`mpc_docking.api`) share: plan
(:mod:`~.plan`), run (:mod:`~.run`), the 3-DOF rendezvous (:mod:`~.rendezvous`), campaign
(:mod:`~.campaign`) and the regeneration of the committed reports (:mod:`~.regenerate`).
Each computes everything first, then writes its outputs atomically."""
