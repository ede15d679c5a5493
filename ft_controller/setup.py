from setuptools import find_packages, setup

package_name = 'ft_controller'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_controller']),
        ('share/ft_controller', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'Computed-torque + PID controller with its own (erroneous) model, torque distribution, '
        'controller node.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
            'ft_controller_node = ft_controller.controller_node:main',
        ],
    },
)
