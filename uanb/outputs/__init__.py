"""Recorded outputs of a real model: the files (:mod:`.formats`), temperatures and a reliability
report from calibration demonstrations (:mod:`.calibrate`, ``python -m uanb calibrate-outputs``),
chosen actions, conformal sets and asks for new outputs (:mod:`.select`,
``python -m uanb select-outputs``), and the kit's own heads' outputs in the native layouts
(:mod:`.export`, ``python -m uanb export-native``)."""
