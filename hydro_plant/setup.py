from glob import glob

from setuptools import find_packages, setup

package_name = "hydro_plant"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["params/*.yaml", "arms/*.yaml", "scenarios/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/params", glob("hydro_plant/params/*.yaml")),
        ("share/" + package_name + "/arms", glob("hydro_plant/arms/*.yaml")),
        ("share/" + package_name + "/scenarios", glob("hydro_plant/scenarios/*.yaml")),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="hydro developers",
    maintainer_email="dev@hydro.local",
    description="Simulated hydrostatic keel drive and its bilinear model",
    license="Apache-2.0",
    entry_points={"console_scripts": ["plant_node = hydro_plant.plant_node:main"]},
)
