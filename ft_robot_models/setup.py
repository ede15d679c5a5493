from setuptools import find_packages, setup

package_name = 'ft_robot_models'

setup(
    name=package_name,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={'ft_robot_models': ['urdf/*.urdf']},
    data_files=[
        ('share/ament_index/resource_index/packages', ['resource/ft_robot_models']),
        ('share/ft_robot_models', ['package.xml']),
    ],
    install_requires=['setuptools'],
    zip_safe=True,
    maintainer='ft-manipulator maintainers',
    maintainer_email='maintainers@ft-manipulator.invalid',
    description=(
        'Robot models of the fault-tolerant manipulators: URDFs, Pinocchio and reduced models, the serial '
        "robot, the five-bar's closed-chain model, planar kinematics, the model interface and the scenario's "
        'model error. Pure (no ROS).'
    ),
    license='Apache-2.0',
)
