"""``python -m dhc_bench``."""

from dhc_bench.cli import main

raise SystemExit(main())
