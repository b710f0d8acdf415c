"""`python -m benchmarks ...` runs the speed suite (`benchmarks/suite.py`)."""
from .suite import main

main()
