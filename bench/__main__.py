"""``python -m dhc_bench.bench``: run the benchmark and print its report."""

from dhc_bench.bench.report import main

raise SystemExit(main())
