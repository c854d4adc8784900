"""ament_python package balancer_plant; also installs with pip."""

from setuptools import find_packages, setup

PACKAGE = 'balancer_plant'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['numpy'],
    zip_safe=True,
    description='2D balancer plant: model, integrator, motor, servo, encoders',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={'console_scripts': [
        'plant_node = balancer_plant.ros.plant_node:main',
        'link_node = balancer_plant.ros.link_node:main',
    ]},
)
