"""hydro_bringup: the hydro command line, launcher, recorder and replay."""
