"""Reproduction and its checks: the papermill driver and the tools around executed notebooks.

* :mod:`~uanb.repro.reproduce`: ``python -m uanb reproduce``, the manifest of notebooks, their
  promised figures and key numbers, staged publishing into ``figures/<mode>/``;
* :mod:`~uanb.repro.notebook_check`: one execution per notebook under nbval;
* :mod:`~uanb.repro.notebook_outputs`: which outputs nbval compares, refreshed on request;
* :mod:`~uanb.repro.output_diff`: key numbers and tables of two output folders compared;
* :mod:`~uanb.repro.kernel_paths`: the CPU kernel paths the kernel-path test tier runs under.
"""
