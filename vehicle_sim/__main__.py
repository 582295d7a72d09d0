"""``python -m vehicle_sim``: see :mod:`vehicle_sim.cli`."""

import sys

from vehicle_sim.cli import main

sys.exit(main())
