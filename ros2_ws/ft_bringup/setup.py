from setuptools import find_packages, setup

package_name = 'ft_bringup'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'ft_bringup': ['config/scenarios/*.yaml', 'config/params/*.yaml',
                               'config/fastdds/*.xml', 'config/campaigns/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_bringup']),
        ('share/ft_bringup', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description='Scenarios, the direct and graph runners, the ft command line, MCAP recorder and player.',
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ft = ft_bringup.cli:main',
            'ft_recorder_node = ft_bringup.recorder_node:main',
        ],
    },
)
