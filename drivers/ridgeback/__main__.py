"""``python -m drivers.ridgeback --profile FILE``: run the Ridgeback driver."""

import sys

from drivers.ridgeback.node import main

sys.exit(main())
