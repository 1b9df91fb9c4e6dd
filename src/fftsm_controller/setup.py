from setuptools import find_packages, setup

package_name = 'fftsm_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The workspace keeps one config/ at its root; the node's YAML is installed here.
        ('share/' + package_name + '/config', ['../../config/controller.yaml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fftsm developers',
    maintainer_email='fftsm@example.com',
    description='NFSMS adaptive fast fixed-time sliding-mode controller and its ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'controller_node = fftsm_controller.controller_node:main',
        ],
    },
)
