"""
hydro_observer: observers for the bilinear model and the NEC extended system.

The numerics import no ROS.
"""
