from setuptools import find_packages, setup

package_name = 'ft_scenario'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_scenario']),
        ('share/ft_scenario', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'The typed scenario: schema, defaults, validation, --set overrides, YAML 1.2 numbers, derived '
        'values. Pure Python, no ROS.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
