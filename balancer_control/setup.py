"""ament_python package balancer_control; also installs with pip."""

from setuptools import find_packages, setup

PACKAGE = 'balancer_control'
# The control laws this package ships, registry name -> class: registered in the entry-point group
# balancer_control.controllers (what balancer_control.registry reads; other packages add theirs
# there too), each with a console script `<name>_controller` that runs the controller node with
# controller:=<name>.
CONTROLLERS = {
    'angular_momentum': 'angular_momentum:AngularMomentumController',
    'angular_momentum_2012': 'angular_momentum:AngularMomentum2012Controller',
    'lqr': 'lqr:LqrController',
    'berkemeier_fearing': 'berkemeier_fearing:BerkemeierFearingController',
    'grizzle': 'grizzle:GrizzleController',
    'angular_momentum_integral': 'angular_momentum_integral:AngularMomentumIntegralController',
}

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
    entry_points={
        'balancer_control.controllers': [f'{name} = {PACKAGE}.controllers.{target}'
                                         for name, target in CONTROLLERS.items()],
        'console_scripts': [
            'sensor_node = balancer_control.ros.sensor_node:main',
            'controller_node = balancer_control.ros.controller_node:main',
            *(f'{name}_controller = balancer_control.ros.controller_node:presets.{name}'
              for name in CONTROLLERS),
        ],
    },
)
