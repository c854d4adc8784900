"""Benchmarks of the balancer packages: `python -P -m bench` (or `make bench`); docs/performance.md.

Nothing here is a test: no timing fails anything. Each section is a function in a registry
(:data:`bench.runner.SECTIONS`) that returns a JSON-ready mapping; the runner prints the tables,
checks the targets (:mod:`bench.targets`) and writes ``bench/results/*.json``.
"""
