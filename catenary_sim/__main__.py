"""``python -m catenary_sim``: the same as the ``catenary-sim`` command."""
import sys

from catenary_sim.cli import main

sys.exit(main())
