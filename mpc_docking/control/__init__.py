"""The receding-horizon controllers: real-time successive convexification on a shrinking
horizon for the 6-DOF docking and the 3-DOF rendezvous (:mod:`~.controller`)."""
