from setuptools import find_packages, setup

package_name = 'fftsm_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'fastdds_loopback.xml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fftsm developers',
    maintainer_email='fftsm@example.com',
    description='Interface contract of the fftsm stack (topics, QoS, codecs).',
    license='Apache-2.0',
)
