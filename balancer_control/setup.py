"""ament_python package balancer_control; also installs with pip."""

from setuptools import find_packages, setup

PACKAGE = 'balancer_control'
# The registered control laws (balancer_control.registry.CONTROLLERS): one console script each,
# `<name>_controller`, that runs the controller node with controller:=<name>. A test checks that
# this list matches the registry.
CONTROLLER_NAMES = ('angular_momentum', 'angular_momentum_2012', 'lqr', 'berkemeier_fearing',
                    'grizzle', 'angular_momentum_integral')

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['numpy', 'scipy', 'balancer_plant'],
    zip_safe=True,
    description='2D balancer controllers, gain design and velocity observer',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={'console_scripts': [
        'sensor_node = balancer_control.ros.sensor_node:main',
        'controller_node = balancer_control.ros.controller_node:main',
        *(f'{name}_controller = balancer_control.ros.controller_node:presets.{name}'
          for name in CONTROLLER_NAMES),
    ]},
)
