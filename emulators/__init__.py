"""Emulators of the robot's hardware controllers, for tests and the bench (no driver, controller or planner)."""
