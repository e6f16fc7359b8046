"""Benchmarks of motionuq (`python -m benchmarks.run [--quick] [NAME...]`, `make bench`).

motionuq's arrays are tiny (18 samples x 4 states): BLAS threads only add overhead, so
every benchmark process runs single-threaded BLAS. Importing this package sets that
before numpy can be imported by any benchmark module; the value is recorded in each
JSON file (`OPENBLAS_NUM_THREADS`).
"""

import os

os.environ["OPENBLAS_NUM_THREADS"] = "1"
