"""Entry point of `python -P -m bench`: one BLAS thread, as in `balancer-sim`, then the runner."""

from balancer_bringup_scripts.entry import single_threaded_blas

single_threaded_blas()  # before bench.runner imports numpy: the first runs time what the CLI gets

from bench.runner import main  # noqa: E402

raise SystemExit(main())
