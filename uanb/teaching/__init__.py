"""Teaching helpers of the notebooks: the computations a lesson shows, not the kit's method.

* :mod:`~uanb.teaching.overconfident`: a seeded, convexly fitted over-confident classifier (01);
* :mod:`~uanb.teaching.synthetic`: synthetic calibrated and over-confident heatmaps (01);
* :mod:`~uanb.teaching.selection_demos`: toy heatmaps and sweeps for the selection lesson (02);
* :mod:`~uanb.teaching.mechanism`: the suction pick-offset curve measured in pybullet (03).
"""
