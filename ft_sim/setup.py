from setuptools import find_packages, setup

package_name = 'ft_sim'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_sim']),
        ('share/ft_sim', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'Plant simulator of the fault-tolerant manipulators: serial and five-bar plants on the models of '
        'ft_robot_models, actuator, fault, brake and sensor models, simulator node.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ft_simulator_node = ft_sim.simulator_node:main',
        ],
    },
)
