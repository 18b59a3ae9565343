"""Navigation: what the controller is told of both bodies (:mod:`~.estimate`) and the
navigators that tell it: the truth, optionally with white noise (:mod:`~.navigator`)."""
