"""A Universal Robots controller emulator: RTDE (30004) and Dashboard (29999) servers over a joint source."""
