"""hydro_controller: NEC control law, baselines and trajectories (numerics import no ROS)."""

from hydro_plant.compiled import keep_cache_with_sources

keep_cache_with_sources()
