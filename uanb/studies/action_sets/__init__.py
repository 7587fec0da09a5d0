"""Conformal action sets on the kit's heads (notebook 10): does the coverage guarantee hold?

For a family's deciding head (the CLIPort-style pick heatmap, the PerAct-style translation
voxels) the study spools the head's maps on expert demonstrations of the calibration split that
no temperature fit used (:mod:`.pool`), scores the expert's action under each nonconformity
score at T = 1 and at the study's fitted T (:mod:`.scores`), and resamples calibration/test
splits of that pool to compare the empirical coverage with its exact law (:mod:`.validity`).
``python -m uanb.studies.action_sets`` runs it per task, resumably, into a committed JSON file.
"""
