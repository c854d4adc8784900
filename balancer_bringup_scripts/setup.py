"""ament_python package balancer_bringup_scripts; also installs with pip."""

from setuptools import find_packages, setup

PACKAGE = 'balancer_bringup_scripts'

setup(
    name=PACKAGE,
    version='0.1.0',
    packages=find_packages(exclude=['test']),
    package_data={PACKAGE: ['scenarios/*.yaml']},
    data_files=[
        ('share/ament_index/resource_index/packages', [f'resource/{PACKAGE}']),
        (f'share/{PACKAGE}', ['package.xml']),
    ],
    install_requires=['numpy', 'PyYAML', 'matplotlib', 'rosbags', 'mcap', 'distributed',
                      'balancer_control', 'balancer_plant'],
    zip_safe=False,
    description='2D balancer bringup, scenarios, offline simulator, metrics, plots, bag tools',
    license='Apache-2.0',
    python_requires='>=3.10',
    entry_points={'console_scripts': [
        'balancer-sim = balancer_bringup_scripts.entry:balancer_sim',
        'balancer-bag = balancer_bringup_scripts.cli_bag:main',
        'balancer-bringup = balancer_bringup_scripts.ros.bringup:main',
        'balancer-cmd = balancer_bringup_scripts.ros.cli_cmd:main',
        'reference_node = balancer_bringup_scripts.ros.reference_node:main',
    ]},
)
