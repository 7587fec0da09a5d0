"""The manifest's notebooks as pytest parameters, each in the xdist group of its study cache."""

from __future__ import annotations

import pytest

from uanb.repro.reproduce import MANIFEST, cache_group

#: one case per notebook; notebooks sharing a study's cache folder run in the same test process
NOTEBOOK_CASES = [pytest.param(spec, id=spec.name, marks=pytest.mark.xdist_group(cache_group(spec)))
                  for spec in MANIFEST]
