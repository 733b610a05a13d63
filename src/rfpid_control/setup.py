"""ament_python package rfpid_control: Cascade PID, Mamdani fuzzy gain scheduler and RBF gain compensator
(FPID/RFPID) and the position-loop and attitude-loop ROS 2 nodes."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_control'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_control <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = ['rfpid_position_loop = rfpid_control.position_loop_node:main',
                   'rfpid_attitude_loop = rfpid_control.attitude_loop_node:main']
# Controller plug-ins (rfpid_control.controller_plugins): ours are registered as anyone's are.
CONTROLLERS = ['cascade = rfpid_control.builtin_controllers:CASCADE',
               'se3 = rfpid_control.builtin_controllers:SE3',
               'indi = rfpid_control.builtin_controllers:INDI',
               'l1 = rfpid_control.builtin_controllers:L1']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('Cascade PID, Mamdani fuzzy gain scheduler and RBF gain compensator (FPID/RFPID) and the '
                 'position-loop and attitude-loop ROS 2 nodes'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS, 'rfpid.controllers': CONTROLLERS},
)
