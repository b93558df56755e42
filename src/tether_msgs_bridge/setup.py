"""ament_python packaging for tether_msgs_bridge (layout as in ros2/examples)."""

import os
import xml.etree.ElementTree as ET

from setuptools import find_packages, setup

package_name = 'tether_msgs_bridge'
here = os.path.dirname(os.path.abspath(__file__))


def manifest_version():
    """Return the version from package.xml, the one place the version number is kept."""
    return ET.parse(os.path.join(here, 'package.xml')).getroot().findtext('version').strip()


setup(
    name=package_name,
    version=manifest_version(),
    packages=find_packages(exclude=['test', 'test.*']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='tether-sim maintainers',
    maintainer_email='maintainers@tether-sim.invalid',
    description='ROS 2 messages, gust commands, MCAP recording and the rerun view for tether_sim.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'tether-gust = tether_msgs_bridge.gust_cli:main',
            'tether-winch = tether_msgs_bridge.winch_cli:main',
            'tether-record = tether_msgs_bridge.recorder_node:main',
        ],
    },
)
