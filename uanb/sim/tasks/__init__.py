"""One small file per task family; :mod:`uanb.sim.registry` names them."""
