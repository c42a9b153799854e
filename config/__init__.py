"""Scenario files shipped with catenary_sim (installed as the package ``catenary_sim.scenarios``)."""
