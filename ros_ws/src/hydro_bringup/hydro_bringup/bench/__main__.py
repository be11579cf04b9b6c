"""`python -m hydro_bringup.bench [NAME ...]`: run benchmarks (hydro_bringup.bench.benchmarks)."""
import sys

from .benchmarks import main

sys.exit(main())
