from setuptools import find_packages, setup

package_name = "hydro_controller"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="hydro developers",
    maintainer_email="dev@hydro.local",
    description="NEC controller, baselines and trajectory generator for the hydrostatic drive, "
    "with ROS 2 nodes.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["nec_controller = hydro_controller.controller_node:main",
                                      "trajectory_node = hydro_controller.trajectory_node:main"]},
)
