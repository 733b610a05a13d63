"""ament_python package rfpid_experiments: Experiments on the controllers: the headless closed loop, flight metrics,
comparisons and their statistics, analysis of recordings, plots and reports."""

from setuptools import find_packages, setup

PACKAGE = 'rfpid_experiments'

DATA_FILES = [
    ('share/ament_index/resource_index/packages', ['resource/' + PACKAGE]),
    ('share/' + PACKAGE, ['package.xml']),
]

# Executables: every node and tool has a console script; setup.cfg puts them in
# lib/<package> so that `ros2 run rfpid_experiments <exe>` finds them after `colcon build`.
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
    description=('Experiments on the controllers: the headless closed loop, flight metrics, comparisons and their '
                 'statistics, analysis of recordings, plots and reports'),
    license='Apache-2.0',
    entry_points={'console_scripts': CONSOLE_SCRIPTS},
)
