from setuptools import find_packages, setup

package_name = 'ft_msgs_py'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_msgs_py']),
        ('share/ft_msgs_py', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'The graph contract: topic names, QoS profiles, labelled Float64MultiArray layouts, stage '
        'and event codes, message <-> numpy conversions.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
