"""Studies of the solvers and of speed: the solver study (:mod:`~.solver_study`,
``mpc-docking compare-solvers``) and the benchmarks (:mod:`~.bench` and :mod:`~.startup`,
``mpc-docking bench``)."""
