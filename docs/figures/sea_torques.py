"""
Print the parts of the sea's torque on the keel along NEC's `offshore` run (docs/sea.md).

Run from the repository: ``.venv/bin/python docs/figures/sea_torques.py``.
"""
import numpy as np

from hydro_controller.closed_loop import run
from hydro_plant import dynamics as dyn
from hydro_plant.plant import HydrostaticPlant
from hydro_plant.scenario import resolve


def main() -> None:
    """Print rms and max of every part of T_sea [kN m], and of gravity for scale."""
    sc = resolve("offshore")
    plant = HydrostaticPlant.for_scenario(sc)
    log = run(sc, "nec").log
    t, q, w = log["time"], log["angle"][:, 0], log["speed"][:, 0]
    inertia = plant.constants[0].inertia
    calm = np.ascontiguousarray(plant.sea[:1])       # the header only: no waves
    total = np.array([dyn.sea_torque(a, b, c, inertia, plant.heel, plant.sea)
                      for a, b, c in zip(q, w, t)])
    lift = np.array([dyn.sea_torque(a, b, c, 0.0, plant.heel, calm) for a, b, c in zip(q, w, t)])
    roll = np.array([inertia * dyn.heel_acceleration(c, plant.heel) for c in t])
    gravity = plant.constants[0].gravity_moment * np.sin(q - log["heel"])
    for name, v in (("all of T_sea", total), ("lift: leeway and the keel's own motion", lift),
                    ("waves (lift and bulb inertia)", total - lift - roll),
                    ("roll, J phi_ddot", roll), ("for scale: gravity", gravity)):
        print(f"{name:40s} rms {np.sqrt(np.mean(v ** 2)) / 1e3:6.1f} kN m   "
              f"max {np.max(np.abs(v)) / 1e3:6.1f} kN m")


if __name__ == "__main__":
    main()
