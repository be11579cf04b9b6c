"""
hydro_plant: the truth plant (a valve-controlled hydrostatic rotary drive) and its bilinear model.

The numerics (`parameters`, `dynamics`, `plant`, `sensors`, `bilinear`, `excitation`)
import no ROS; `plant_node` is the thin ROS 2 adapter.
"""

from hydro_plant.compiled import keep_cache_with_sources

keep_cache_with_sources()
