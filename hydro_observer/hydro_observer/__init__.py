"""hydro_observer: observers for the bilinear model and the NEC extended system (numerics import no ROS)."""
