"""
hydro_observer: observers for the bilinear model and the NEC extended system.

The numerics import no ROS.
"""

from hydro_plant.compiled import keep_cache_with_sources

keep_cache_with_sources()
