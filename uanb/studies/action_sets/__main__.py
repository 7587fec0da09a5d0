"""``python -m uanb.studies.action_sets``: see :mod:`uanb.studies.action_sets.run`."""

import sys

from .run import main

sys.exit(main())
