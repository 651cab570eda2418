"""``python -m replication.bench WHAT``: see ``replication.bench``."""

import sys

from replication.bench import main

sys.exit(main())
