"""``python -m replication.report``: see ``replication.report.build``."""

import sys

from replication.report.build import main

sys.exit(main())
