"""The benchmarks as an (editable) distribution, so that `python -P -m bench` finds them.

`python -P` leaves the working directory off sys.path (the package folders at the repository root
would shadow the installed packages), so `make bench` installs this folder as the package `bench`.
"""

from setuptools import setup

setup(
    name='balancer-bench',
    version='0.1.0',
    packages=['bench'],
    package_dir={'bench': '.'},
    description='Benchmarks of the balancer packages (not a library; nothing depends on it)',
    license='Apache-2.0',
    python_requires='>=3.10',
)
