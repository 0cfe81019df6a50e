"""The UR controller's state codes the driver reads (RTDE) and their names (RTDE and the Dashboard server).

Robot modes, safety modes and runtime states as the RTDE guide numbers them. The safety codes are
Universal_Robots_Client_Library@c5d1e26c include/ur_client_library/ur/datatypes.h:52-75 (``SafetyMode``,
1-22) and Universal_Robots_ROS2_Driver@696e1a7b ur_dashboard_msgs/msg/SafetyStatus.msg:1-22 (the
Dashboard's ``safetystatus``, 1-23; 14-23 exist on e-Series only); neither assigns 21. The Dashboard prints
the same names (``Safetystatus: IMMI_SAFEGUARD_STOP``). The emulator states these facts on its own
(``emulators/ur/modes.py``).
"""

from __future__ import annotations

ROBOT_MODE_RUNNING = 7
ROBOT_MODE_NAMES = {-1: "NO_CONTROLLER", 0: "DISCONNECTED", 1: "CONFIRM_SAFETY", 2: "BOOTING", 3: "POWER_OFF",
                    4: "POWER_ON", 5: "IDLE", 6: "BACKDRIVE", 7: "RUNNING", 8: "UPDATING_FIRMWARE"}

SAFETY_MODE_NAMES = {
    1: "NORMAL", 2: "REDUCED", 3: "PROTECTIVE_STOP", 4: "RECOVERY", 5: "SAFEGUARD_STOP", 6: "SYSTEM_EMERGENCY_STOP",
    7: "ROBOT_EMERGENCY_STOP", 8: "VIOLATION", 9: "FAULT", 10: "VALIDATE_JOINT_ID", 11: "UNDEFINED_SAFETY_MODE",
    12: "AUTOMATIC_MODE_SAFEGUARD_STOP", 13: "SYSTEM_THREE_POSITION_ENABLING_STOP",
    14: "TP_THREE_POSITION_ENABLING_STOP", 15: "IMMI_EMERGENCY_STOP", 16: "IMMI_SAFEGUARD_STOP",
    17: "PROFISAFE_WAITING_FOR_PARAMETERS", 18: "PROFISAFE_AUTOMATIC_MODE_SAFEGUARD_STOP",
    19: "PROFISAFE_SAFEGUARD_STOP", 20: "PROFISAFE_EMERGENCY_STOP", 22: "SAFETY_API_SAFEGUARD_STOP",
    23: "IO_PLANE_STOP",
}
SAFETY_MODES_OK = {1: "NORMAL", 2: "REDUCED"}
"""Safety modes in which the arm may move; every other one is a stop the driver waits out (never clears)."""

RUNTIME_PLAYING = 2
RUNTIME_NAMES = {0: "STOPPING", 1: "STOPPED", 2: "PLAYING", 3: "PAUSING", 4: "PAUSED", 5: "RESUMING"}


def safety_mode_name(code: int) -> str:
    """The name of safety mode ``code``; an unassigned code is named by its number (never taken for NORMAL)."""
    return SAFETY_MODE_NAMES.get(code, f"{code} (unknown safety mode)")
