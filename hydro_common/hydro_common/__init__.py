"""
hydro_common: what every layer of hydro shares, and nothing else.

`errors` (the error every file and value check raises), `safe_yaml` (the one YAML loader for
files that may be hostile) and `heel_frame` (the heel as an IMU orientation). It imports no
ROS and no other hydro package, so nothing here can import back.
"""
