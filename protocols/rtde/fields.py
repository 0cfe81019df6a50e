"""The controller's RTDE field names and their types, as the public RTDE guide lists them.

``OUTPUTS`` are the fields a client may subscribe to (controller → client); ``INPUTS`` the fields it may
write (client → controller). The general-purpose input registers appear in both: a client can read back
what it (or another client) wrote. Registers 0–23 are shared with fieldbuses; 24–47 are reserved for
external RTDE clients (PolyScope ≥ 3.9 / 5.3).
"""

from __future__ import annotations

from types import MappingProxyType

from protocols.rtde.types import FieldType

B, U8, U32, I32, U64, D = (FieldType.BOOL, FieldType.UINT8, FieldType.UINT32, FieldType.INT32, FieldType.UINT64,
                           FieldType.DOUBLE)
V3, V6, V6I = FieldType.VECTOR3D, FieldType.VECTOR6D, FieldType.VECTOR6INT32

REGISTER_COUNT = 48
"""Integer and double registers per direction (numbered 0–47)."""

EXTERNAL_REGISTERS = range(24, 48)
"""Registers reserved for external RTDE clients; 0–23 may also be written by a fieldbus."""


def _registers(direction: str) -> dict[str, FieldType]:
    fields: dict[str, FieldType] = {
        f"{direction}_bit_registers0_to_31": U32,
        f"{direction}_bit_registers32_to_63": U32,
    }
    fields.update({f"{direction}_bit_register_{n}": B for n in range(64, 128)})
    fields.update({f"{direction}_int_register_{n}": I32 for n in range(REGISTER_COUNT)})
    fields.update({f"{direction}_double_register_{n}": D for n in range(REGISTER_COUNT)})
    return fields


_INPUT_ONLY: dict[str, FieldType] = {
    "speed_slider_mask": U32,
    "speed_slider_fraction": D,
    "standard_digital_output_mask": U8,
    "standard_digital_output": U8,
    "configurable_digital_output_mask": U8,
    "configurable_digital_output": U8,
    "tool_digital_output_mask": U8,
    "tool_digital_output": U8,
    "standard_analog_output_mask": U8,
    "standard_analog_output_type": U8,
    "standard_analog_output_0": D,
    "standard_analog_output_1": D,
    "external_force_torque": V6,
}

_OUTPUT_ONLY: dict[str, FieldType] = {
    "timestamp": D,
    "target_q": V6, "target_qd": V6, "target_qdd": V6, "target_current": V6, "target_moment": V6,
    "actual_q": V6, "actual_qd": V6, "actual_current": V6, "actual_current_window": V6,
    "actual_current_as_torque": V6, "joint_control_output": V6,
    "actual_TCP_pose": V6, "actual_TCP_speed": V6, "actual_TCP_force": V6,
    "target_TCP_pose": V6, "target_TCP_speed": V6, "tcp_offset": V6,
    "actual_TCP_acceleration": V6, "target_TCP_acceleration": V6,
    "actual_digital_input_bits": U64, "actual_configurable_digital_input_bits": U64,
    "joint_temperatures": V6,
    "actual_execution_time": D, "target_execution_time": D,
    "robot_mode": I32, "joint_mode": V6I, "safety_mode": I32, "safety_status": I32,
    "actual_tool_accelerometer": V3,
    "speed_scaling": D, "target_speed_fraction": D,
    "actual_momentum": D, "actual_main_voltage": D, "actual_robot_voltage": D, "actual_robot_current": D,
    "actual_joint_voltage": V6,
    "actual_digital_output_bits": U64, "actual_configurable_digital_output_bits": U64,
    "runtime_state": U32,
    "elbow_position": V3, "elbow_velocity": V3,
    "robot_status_bits": U32, "safety_status_bits": U32,
    "analog_io_types": U32,
    "standard_analog_input0": D, "standard_analog_input1": D,
    "standard_analog_output0": D, "standard_analog_output1": D,
    "io_current": D,
    "actual_robot_energy_consumed": D, "actual_robot_braking_energy_dissipated": D,
    "encoder0_raw": I32, "encoder1_raw": I32,
    "euromap67_input_bits": U32, "euromap67_output_bits": U32,
    "euromap67_24V_voltage": D, "euromap67_24V_current": D,
    "tool_mode": U32, "tool_analog_input_types": U32, "tool_analog_input0": D, "tool_analog_input1": D,
    "tool_output_voltage": I32, "tool_output_current": D, "tool_temperature": D,
    "tool_output_mode": U8, "tool_digital_output0_mode": U8, "tool_digital_output1_mode": U8,
    "tcp_force_scalar": D,
    "joint_position_deviation_ratio": D, "collision_detection_ratio": D,
    "ft_raw_wrench": V6, "wrench_calc_from_currents": V6,
    "payload": D, "payload_cog": V3, "payload_inertia": V6,
    "script_control_line": U32,
    "time_scale_source": I32,
    "target_gravity": V3, "target_base_acceleration": V6, "control_step": U64, "target_base_wrench": V6,
}

INPUTS: MappingProxyType[str, FieldType] = MappingProxyType({**_INPUT_ONLY, **_registers("input")})
"""Fields a client may write, by name."""

OUTPUTS: MappingProxyType[str, FieldType] = MappingProxyType(
    {**_OUTPUT_ONLY, **_registers("output"), **_registers("input")})
"""Fields a client may subscribe to, by name (the input registers included)."""


def input_int_register(n: int) -> str:
    return f"input_int_register_{n}"


def input_double_register(n: int) -> str:
    return f"input_double_register_{n}"


def output_int_register(n: int) -> str:
    return f"output_int_register_{n}"


def output_double_register(n: int) -> str:
    return f"output_double_register_{n}"
