"""
Identification: the drive's parameters estimated from what its sensors recorded.

`excitation` (the valve signals an experiment plays), `joint` (one joint's drive from a
recording: land coefficient, bulk modulus, friction, payload), `arm` (the crane's geometry and
payloads from its joints' recordings) and `identified_params` (the parameter document written
from an estimate). Reads the physics; nothing of the physics reads it.
"""
