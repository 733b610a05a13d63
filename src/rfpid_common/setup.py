"""ament_python package rfpid_common: What every RFPID package shares: parameter specs and the YAML parameter
files, the topic contract, rclpy node support, StateEstimate and quaternion helpers."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_common'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_common <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = []

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('What every RFPID package shares: parameter specs and the YAML parameter files, the topic contract, '
                 'rclpy node support, StateEstimate and quaternion helpers'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
