"""ament_python package rfpid_bringup: The rfpid command, the launcher and its process supervisor, the isolated
ROS environment, the Foxglove bridge and the launch file of the node graph; installs the parameter files."""

import glob
import os

from setuptools import find_packages, setup

PACKAGE = 'rfpid_bringup'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# The project's YAML configuration lives in the workspace's top-level config/
# folder (with the tuned files of config/tuned/ and the scenarios of config/scenarios/); it is installed under
# share/rfpid_bringup/config, where rfpid_common.config_files finds it through
# the ament index. The launch files install under share/rfpid_bringup/launch.
os.chdir(os.path.dirname(os.path.abspath(__file__)))
DATA_FILES.append(('share/' + PACKAGE + '/config', sorted(glob.glob('../../config/*.yaml'))))
DATA_FILES.append(('share/' + PACKAGE + '/config/tuned', sorted(glob.glob('../../config/tuned/*.yaml'))))
DATA_FILES.append(('share/' + PACKAGE + '/config/scenarios', sorted(glob.glob('../../config/scenarios/*.yaml'))))
DATA_FILES.append(('share/' + PACKAGE + '/launch', sorted(glob.glob('launch/*.launch.py'))))

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_bringup <exe>` finds them after `colcon build`.
CONSOLE_SCRIPTS = ['rfpid = rfpid_bringup.cli:main',
                   'rfpid_foxglove_bridge = rfpid_bringup.foxglove_bridge_node:main']

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=DATA_FILES,
    package_data={PACKAGE: ['fastdds_profile.xml']},
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='RFPID maintainers',
    maintainer_email='maintainers@rfpid.invalid',
    description=('The rfpid command, the launcher and its process supervisor, the isolated ROS environment, '
                 'the Foxglove bridge and the launch file of the node graph; installs the parameter files'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
