"""Python package set-up for catkin (catkin_python_setup in CMakeLists.txt)."""
from catkin_pkg.python_setup import generate_distutils_setup
from setuptools import setup

setup(**generate_distutils_setup(
    packages=["hybrid_vs", "hybrid_vs.arm", "hybrid_vs.calibration", "hybrid_vs.experiments", "hybrid_vs.perception",
              "hybrid_vs.planning", "hybrid_vs.ros", "hybrid_vs.sim"],
    package_dir={"": "src"},
))
