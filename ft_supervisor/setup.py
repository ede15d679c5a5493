from setuptools import find_packages, setup

package_name = 'ft_supervisor'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_supervisor']),
        ('share/ft_supervisor', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'Fault detection, the recovery state machine, trajectory planning and inverse kinematics; '
        'supervisor and planner nodes.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ft_supervisor_node = ft_supervisor.supervisor_node:main',
            'ft_planner_node = ft_supervisor.planner_node:main',
        ],
    },
)
