"""``python -m catenary_sim.nodes catenary|pantograph [flags]``: a node process (used by catenary-sim launch)."""
import sys

from catenary_sim.cli.nodes import catenary_node_main, pantograph_node_main

role, rest = sys.argv[1], sys.argv[2:]
sys.exit({'catenary': catenary_node_main, 'pantograph': pantograph_node_main}[role](rest))
