"""ament_python package balancer_control; also installs with pip."""

from setuptools import find_packages, setup

PACKAGE = 'balancer_control'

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
    entry_points={'console_scripts': []},
)
