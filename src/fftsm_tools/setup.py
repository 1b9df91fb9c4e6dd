from glob import glob

from setuptools import find_packages, setup

package_name = 'fftsm_tools'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={package_name: ['py.typed', 'report/templates/*.html']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/' + package_name]),
        ('share/' + package_name, ['package.xml']),
        # The workspace's config/ (node YAMLs and scenarios) is installed with the tools.
        ('share/' + package_name + '/config', glob('../../config/*.yaml')),
        ('share/' + package_name + '/config/scenarios', glob('../../config/scenarios/*.yaml')),
        ('share/' + package_name + '/config/studies', glob('../../config/studies/*.yaml')),
        ('share/' + package_name + '/config/layouts', glob('../../config/layouts/*')),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='fftsm developers',
    maintainer_email='fftsm@example.com',
    description='fftsm tools: headless runs, reproduction, launcher, recorder, reports.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'fftsm = fftsm_tools.cli:main',
        ],
    },
)
