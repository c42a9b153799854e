"""catenary_sim: dynamics of railway current collection (pantograph-catenary interaction).

The physics core (config, model, statics, analytic) is pure numpy/scipy and imports nothing from ROS.
"""
__version__ = '0.13.0'
