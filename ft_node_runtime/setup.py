from setuptools import find_packages, setup

package_name = 'ft_node_runtime'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_node_runtime']),
        ('share/ft_node_runtime', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'The node runtime of the graph: node base class, run loop and teardown watchdog, the lockstep '
        'protocol of the nodes, the in-process bus of the composed layout.'
    ),
    license='Apache-2.0',
    entry_points={
        'console_scripts': [
        ],
    },
)
