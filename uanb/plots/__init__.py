"""Figures of the kit, one module per topic (matplotlib is imported only when a figure is drawn).

* :mod:`~uanb.plots.calibration`: reliability diagrams, heatmap panels, the shared colours;
* :mod:`~uanb.plots.selection`: greedy against UA on toy heatmaps, τ and T sweeps, speed;
* :mod:`~uanb.plots.tasks`: the Ravens-style scenes, rollouts and pick-offset curves;
* :mod:`~uanb.plots.rlbench`: the RLBench-style cameras, point clouds and virtual views;
* :mod:`~uanb.plots.cliport`: the CLIPort-style study's figures.

The top layer of the package: plots read results, nothing below imports them.
"""
