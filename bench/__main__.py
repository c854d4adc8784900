"""Entry point of `python -P -m bench`."""

from bench.runner import main

raise SystemExit(main())
