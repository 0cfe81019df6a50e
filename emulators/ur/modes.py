"""The UR controller's state codes as RTDE reports them and the names the Dashboard server prints.

Values from the RTDE guide (``robot_mode``, ``safety_mode``, ``runtime_state``, ``joint_mode``,
``robot_status_bits``, ``safety_status_bits``); the Dashboard prints the member names
(``Robotmode: RUNNING``, ``Safetymode: PROTECTIVE_STOP``). The safety codes 1-13 and the e-Series ones
14-22 are Universal_Robots_Client_Library@c5d1e26c include/ur_client_library/ur/datatypes.h:52-75
(``SafetyMode``); 23 (``IO_PLANE_STOP``) is Universal_Robots_ROS2_Driver@696e1a7b
ur_dashboard_msgs/msg/SafetyStatus.msg:22. Neither assigns 21.
"""

from __future__ import annotations

from enum import IntEnum, IntFlag


class RobotMode(IntEnum):
    NO_CONTROLLER = -1
    DISCONNECTED = 0
    CONFIRM_SAFETY = 1
    BOOTING = 2
    POWER_OFF = 3
    POWER_ON = 4
    IDLE = 5
    BACKDRIVE = 6
    RUNNING = 7
    UPDATING_FIRMWARE = 8


class SafetyMode(IntEnum):
    NORMAL = 1
    REDUCED = 2
    PROTECTIVE_STOP = 3
    RECOVERY = 4
    SAFEGUARD_STOP = 5
    SYSTEM_EMERGENCY_STOP = 6
    ROBOT_EMERGENCY_STOP = 7
    VIOLATION = 8
    FAULT = 9
    VALIDATE_JOINT_ID = 10
    UNDEFINED_SAFETY_MODE = 11
    AUTOMATIC_MODE_SAFEGUARD_STOP = 12
    SYSTEM_THREE_POSITION_ENABLING_STOP = 13
    TP_THREE_POSITION_ENABLING_STOP = 14
    IMMI_EMERGENCY_STOP = 15
    IMMI_SAFEGUARD_STOP = 16
    PROFISAFE_WAITING_FOR_PARAMETERS = 17
    PROFISAFE_AUTOMATIC_MODE_SAFEGUARD_STOP = 18
    PROFISAFE_SAFEGUARD_STOP = 19
    PROFISAFE_EMERGENCY_STOP = 20
    SAFETY_API_SAFEGUARD_STOP = 22
    IO_PLANE_STOP = 23


E_SERIES_SAFETY_MODES = frozenset(m for m in SafetyMode if m.value >= SafetyMode.TP_THREE_POSITION_ENABLING_STOP)
"""Safety modes only an e-Series controller reports (14 and up: the teach pendant's three-position enabling
device, IMMI, PROFIsafe, the safety API, the IO plane)."""


class RuntimeState(IntEnum):
    """``runtime_state``: the program's state (the Dashboard's ``programState`` prints STOPPED/PLAYING/PAUSED)."""

    STOPPING = 0
    STOPPED = 1
    PLAYING = 2
    PAUSING = 3
    PAUSED = 4
    RESUMING = 5


class JointMode(IntEnum):
    SHUTTING_DOWN = 236
    PART_D_CALIBRATION = 237
    BACKDRIVE = 238
    POWER_OFF = 239
    NOT_RESPONDING = 245
    MOTOR_INITIALISATION = 246
    BOOTING = 247
    BOOTLOADER = 249
    VIOLATION = 251
    FAULT = 252
    RUNNING = 253
    IDLE = 255


class RobotStatusBits(IntFlag):
    POWER_ON = 1 << 0
    PROGRAM_RUNNING = 1 << 1
    TEACH_BUTTON_PRESSED = 1 << 2
    POWER_BUTTON_PRESSED = 1 << 3


class SafetyStatusBits(IntFlag):
    NORMAL_MODE = 1 << 0
    REDUCED_MODE = 1 << 1
    PROTECTIVE_STOPPED = 1 << 2
    RECOVERY_MODE = 1 << 3
    SAFEGUARD_STOPPED = 1 << 4
    SYSTEM_EMERGENCY_STOPPED = 1 << 5
    ROBOT_EMERGENCY_STOPPED = 1 << 6
    EMERGENCY_STOPPED = 1 << 7
    VIOLATION = 1 << 8
    FAULT = 1 << 9
    STOPPED_DUE_TO_SAFETY = 1 << 10
