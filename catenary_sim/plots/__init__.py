"""Figures (matplotlib, Agg backend): an edge of the project, never imported by the physics core."""
import matplotlib

matplotlib.use('Agg')
