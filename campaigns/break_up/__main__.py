"""``python -m campaigns.break_up``."""

import sys

from . import main

sys.exit(main())
