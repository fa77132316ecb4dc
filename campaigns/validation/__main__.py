"""``python -m campaigns.validation``."""

import sys

from . import main

sys.exit(main())
