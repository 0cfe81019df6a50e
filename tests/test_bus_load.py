"""The Ridgeback part of ``htmpc-stack bench-driver`` (htmpc_stack.bus_load): the frame-bit formula, Clearpath's rate,
the classification of what a sniffer sees, and a short run against both firmwares."""

from __future__ import annotations

import threading
from pathlib import Path

import pytest

from htmpc_stack.bus_load import (
    KEEP,
    SeenFrame,
    bench_profile,
    clearpath_rate,
    format_bus_report,
    frame_bits,
    run_bus_bench,
    tally,
)


def test_a_29_bit_data_frame_is_67_plus_8n_bits_and_the_worst_stuffing_adds_a_bit_per_4() -> None:
    # SOF 1, id 11, SRR 1, IDE 1, id 18, RTR 1, r1 r0 2, DLC 4, data 8n, CRC 15, delimiter 1, ACK 2, EOF 7, IFS 3
    assert frame_bits(0) == 1 + 11 + 1 + 1 + 18 + 1 + 2 + 4 + 15 + 1 + 2 + 7 + 3 == 67
    assert frame_bits(4) == 99 and frame_bits(8) == 131
    assert frame_bits(0, stuffing=True) == 67 + 53 // 4 == 80  # 54 bits from SOF to the CRC, one stuff bit per 4
    assert frame_bits(8, stuffing=True) == 131 + (53 + 64) // 4 == 160
    with pytest.raises(ValueError):
        frame_bits(9)


def test_clearpaths_rate_from_its_sources() -> None:
    # 25 Hz (ridgeback_base.cpp:111) x (4 SpeedSet of 4 bytes + 4 power requests + 4 one-byte power replies)
    rate = clearpath_rate()
    assert rate["frames_per_s"] == 25 * 12 == 300
    assert rate["bits_per_s"] == 25 * (4 * 99 + 4 * 67 + 4 * 75) == 24_100
    assert rate["load_percent"] == pytest.approx(2.41)


def frames_of_one_cycle(t: float, streamed: bool) -> list[SeenFrame]:
    out = []
    for device in (5, 4, 2, 3):
        out.append(SeenFrame(t, 0x02020480 | device, bytes(4)))  # SpeedSet
        out.append(SeenFrame(t, 0x02021600 | device, b""))  # power request
        out.append(SeenFrame(t, 0x02021600 | device, b"\x00"))  # its reply
        if streamed:
            out += [SeenFrame(t, api | device, bytes(4)) for api in (0x02021540, 0x02021500)]
            out.append(SeenFrame(t, 0x02021480 | device, bytes(2)))
        else:
            for api, size in ((0x02021540, 4), (0x02021500, 4), (0x020215C0, 1)):
                out += [SeenFrame(t, api | device, b""), SeenFrame(t, api | device, bytes(size))]
    return out


def test_the_host_traffic_is_its_frames_and_the_replies_they_solicit() -> None:
    streamed = tally([f for k in range(25) for f in frames_of_one_cycle(0.04 * k, True)], 1.0)
    assert streamed["frames_per_s"] == {"setpoints": 100, "requests": 100, "host_writes": 0, "solicited": 100,
                                        "streamed": 300, "other": 0}
    assert streamed["host_frames_per_s"] == 300 and streamed["within_target"]
    assert streamed["host_share_of_clearpath"] == pytest.approx(1.0)
    assert streamed["host_load_percent"] == pytest.approx(2.41)
    polled = tally([f for k in range(25) for f in frames_of_one_cycle(0.04 * k, False)], 1.0)
    assert polled["host_frames_per_s"] == 900 and not polled["within_target"]
    assert polled["frames_per_s"]["streamed"] == 0
    lines = format_bus_report({"clearpath": clearpath_rate(), "target_share": 1.1,
                               "firmwares": {"streamed": {**streamed, "supervisor_reports": []}}})
    assert "Clearpath's driver 300 frames/s" in lines[0] and "within the target" in lines[1]


def test_the_bench_runs_only_the_bases_processes_on_free_ports(tmp_path: Path) -> None:
    profile = bench_profile("polled", tmp_path / "p.yaml")
    assert [n for g in profile.groups for n in g] == list(KEEP)
    emulator, driver = profile.process("ridgeback_emulator").settings, profile.process("ridgeback").settings
    assert emulator["feedback"] == "polled" and emulator["slcan_port"] != 29537
    assert driver["can"]["channel"] == f"socket://127.0.0.1:{emulator['slcan_port']}" and driver["backend"] == "can"


@pytest.mark.slow
@pytest.mark.realtime
def test_a_short_run_against_both_firmwares(tmp_path: Path) -> None:
    result = run_bus_bench(4.0, tmp_path / "logs", 60.0, threading.Event())
    streamed, polled = result["firmwares"]["streamed"], result["firmwares"]["polled"]
    # streaming firmware: only the power flag is requested, the set-points at 25 Hz: Clearpath's rate, +10 % at most
    assert streamed["within_target"], streamed
    assert streamed["frames_per_s"]["streamed"] > 100 and streamed["frames_per_s"]["setpoints"] <= 110
    # polling firmware: speed, position, fault and power of each wheel each 25 Hz cycle
    assert 4 * 4 * 25 * 0.6 <= polled["frames_per_s"]["requests"] <= 4 * 4 * 25 * 1.1, polled
    assert polled["frames_per_s"]["streamed"] < 5, polled
