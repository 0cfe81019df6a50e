"""``python -m mocap_bridge --profile FILE``: run the motion-capture bridge."""

import sys

from mocap_bridge.node import main

sys.exit(main())
