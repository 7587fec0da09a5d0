"""Studies: the pipelines behind the notebooks (calibration, τ sweeps, test tables), one per head family."""
