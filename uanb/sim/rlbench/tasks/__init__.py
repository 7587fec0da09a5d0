"""The RLBench-style tasks, one small file each (numbers at the top); see :mod:`uanb.sim.rlbench`."""
