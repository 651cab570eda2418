import os
import sys

for _var in ("OMP_NUM_THREADS", "MKL_NUM_THREADS", "OPENBLAS_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

try:
    from replication.cli import main  # noqa: E402
except KeyboardInterrupt:  # Ctrl-C while the libraries load
    print("interrupted", file=sys.stderr)
    sys.exit(130)

sys.exit(main())
