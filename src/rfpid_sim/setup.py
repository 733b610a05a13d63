"""ament_python package rfpid_sim: The quadrotor plant of the paper (eq. 1-5): dynamics, rotor mixing, air drag,
flight envelope, sim timing, and the plant ROS 2 node."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_sim'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_sim <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = ['rfpid_plant = rfpid_sim.plant_node:main']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('The quadrotor plant of the paper (eq. 1-5): dynamics, rotor mixing, air drag, flight envelope, '
                 'sim timing, and the plant ROS 2 node'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
