"""The keyframe heads' studies (PerAct- and RVT-style) and PerAct's exact arm: each family's
configuration (:mod:`.peract`, :mod:`.rvt`, :mod:`.peract_exact`), their shared analyses
(:mod:`.analysis`), pre-registrations (:mod:`.preregistration` and one per family) and the
background runners (``python -m uanb.studies.keyframe.peract_run``, ``.rvt_run``,
``.peract_exact_run``; the shared stages are :mod:`.run`)."""
