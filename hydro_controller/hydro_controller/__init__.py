"""hydro_controller: NEC control law, baselines and trajectories (numerics import no ROS)."""
