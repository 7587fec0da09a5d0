"""uanb: calibrated, uncertainty-aware deployment of discrete-action imitation policies.

The core (:mod:`uanb.calibration`, :mod:`uanb.selection`) needs only numpy and scipy.
Submodules are imported on demand so that ``python -m uanb bootstrap`` works with a bare
Python before any dependency is installed.
"""

__version__ = "0.1.0"
