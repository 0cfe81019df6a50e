"""``python -m drivers.ur10 --profile FILE``: run the UR10 driver."""

import sys

from drivers.ur10.node import main

sys.exit(main())
