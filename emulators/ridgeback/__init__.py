"""Emulator of the Ridgeback base's four Puma motor drivers on an emulated CAN bus (docs/RIDGEBACK_EMULATOR.md)."""
