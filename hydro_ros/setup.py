from setuptools import find_packages, setup

package_name = "hydro_ros"

setup(
    name=package_name,
    version="0.1.0",
    packages=find_packages(exclude=["test"]),
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + package_name]),
        ("share/" + package_name, ["package.xml"]),
    ],
    install_requires=["setuptools"],
    tests_require=["pytest"],
    zip_safe=False,
    maintainer="hydro developers",
    maintainer_email="dev@hydro.local",
    description="The ROS plumbing every hydro node shares",
    license="Apache-2.0",
)
