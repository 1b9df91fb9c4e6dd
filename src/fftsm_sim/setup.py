from setuptools import find_packages, setup

package_name = 'fftsm_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'description/*.urdf']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        ('share/' + package_name + '/urdf', ['fftsm_sim/description/fftsm_arm.urdf']),
        # The workspace keeps one config/ at its root; the node's YAML is installed here.
        ('share/' + package_name + '/config', ['../../config/sim.yaml']),
    ],
    install_requires=['setuptools'],
    zip_safe=False,
    maintainer='fftsm developers',
    maintainer_email='fftsm@example.com',
    description='Free-floating space manipulator simulator (Pinocchio) and its ROS 2 node.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'sim_node = fftsm_sim.sim_node:main',
        ],
    },
)
