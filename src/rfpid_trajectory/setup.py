"""ament_python package rfpid_trajectory: Figure-8, saddle and urban reference routes, the urban planner and time
parameterisation, and the trajectory ROS 2 node."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_trajectory'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_trajectory <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = ['rfpid_trajectory = rfpid_trajectory.trajectory_node:main']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('Figure-8, saddle and urban reference routes, the urban planner and time parameterisation, and the '
                 'trajectory ROS 2 node'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
