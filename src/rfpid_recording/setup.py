"""ament_python package rfpid_recording: MCAP recording as rosbag2 writes it: the writer, message definitions, the
recorder node, the reader, replay and recovery."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_recording'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_recording <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = ['rfpid_recorder = rfpid_recording.recorder_node:main']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('MCAP recording as rosbag2 writes it: the writer, message definitions, the recorder node, the reader, '
                 'replay and recovery'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
