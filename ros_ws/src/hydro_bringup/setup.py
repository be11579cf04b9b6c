from setuptools import find_packages, setup

package_name = "hydro_bringup"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    package_data={package_name: ["config/*.yaml", "config/*.json", "config/*.xml"]},
    include_package_data=True,
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
        ("share/" + package_name + "/config",
         ["hydro_bringup/config/hydro.yaml", "hydro_bringup/config/crane.yaml",
          "hydro_bringup/config/foxglove_layout.json",
          "hydro_bringup/config/fastdds_writers.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="hydro developers",
    maintainer_email="dev@hydro.local",
    description="Launcher, recorder, replay and the hydro command line of the hydro suite.",
    license="Apache-2.0",
    entry_points={"console_scripts": ["hydro = hydro_bringup.cli:entry",
                                      "recorder = hydro_bringup.bag.recorder:main",
                                      "fault_injector = hydro_bringup.launch.fault_injector:main",
                                      "container = hydro_bringup.launch.container:main",
                                      "live_view = hydro_bringup.live.live_view:main"]},
)
