#!/usr/bin/env python3
"""Read every arm's full-rate state frames from a running vinebank bank over
iceoryx2 shared memory (same host), and print each arm's frame rate.

    pip install iceoryx2==0.10.0
    python3 examples/python/arm_state_iceoryx2.py --bank small-3 --arms 0 1 2 --seconds 5

The bank must run with `[transport] local = "iceoryx2"`; --prefix must be the
bank's `iceoryx2_prefix` (or the VINEBANK_ICEORYX2_PREFIX its processes got).
The frame layout is `vinebank::ArmStateFrame` (docs/reference/state-frame.md). With --json the script prints one JSON summary line per arm
(frames, rate_hz, first/last seq, repeats, out_of_order, last phase).
"""

import argparse
import ctypes
import json
import time

import iceoryx2 as iox2


class ArmStateFrame(ctypes.Structure):
    """vinebank::ArmStateFrame, 128 bytes, align 8."""

    _fields_ = [
        ("version", ctypes.c_uint32),
        ("arm", ctypes.c_uint32),
        ("seq", ctypes.c_uint64),
        ("time_s", ctypes.c_double),
        ("phase", ctypes.c_uint32),
        ("faults", ctypes.c_uint32),
        ("target_apple", ctypes.c_int64),
        ("length_m", ctypes.c_double),
        ("pitch_deg", ctypes.c_double),
        ("rotation_deg", ctypes.c_double),
        ("set_length_m", ctypes.c_double),
        ("set_pitch_deg", ctypes.c_double),
        ("set_rotation_deg", ctypes.c_double),
        ("motor_deg", ctypes.c_double * 3),
        ("length_motor_deg", ctypes.c_double),
        ("pressure_pa", ctypes.c_double),
    ]

    @staticmethod
    def type_name() -> str:
        return "vinebank::ArmStateFrame"


PHASES = ["idle", "aim", "extend", "grasp", "detach", "release", "retract", "halted"]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--bank", required=True, help="the bank's name")
    ap.add_argument("--arms", type=int, nargs="+", required=True, help="arm ids to read")
    ap.add_argument("--prefix", default="vinebank_", help="the bank's iceoryx2 prefix")
    ap.add_argument("--seconds", type=float, default=5.0, help="how long to read")
    ap.add_argument("--json", action="store_true", help="one JSON line per arm")
    args = ap.parse_args()
    assert ctypes.sizeof(ArmStateFrame) == 128

    iox2.set_log_level_from_env_or(iox2.LogLevel.Warn)
    config = iox2.config.default()
    config.global_cfg.prefix = iox2.FileName.new(args.prefix)
    node = iox2.NodeBuilder.new().config(config).signal_handling_mode(iox2.SignalHandlingMode.Disabled).create(iox2.ServiceType.Ipc)
    readers = {}
    for arm in args.arms:
        name = iox2.ServiceName.new(f"vinebank/{args.bank}/arm/{arm}/state")
        service = (
            node.service_builder(name)
            .publish_subscribe(ArmStateFrame)
            .max_publishers(1)
            .open_or_create()
        )
        readers[arm] = service.subscriber_builder().create()
    stats = {a: {"frames": 0, "first_seq": None, "last_seq": None, "repeats": 0, "out_of_order": 0, "phase": None} for a in args.arms}
    t0 = time.monotonic()
    first_at = {}
    last_at = {}
    while time.monotonic() - t0 < args.seconds:
        got = False
        for arm, sub in readers.items():
            while True:
                sample = sub.receive()
                if sample is None:
                    break
                got = True
                f = sample.payload().contents
                s = stats[arm]
                if s["last_seq"] is not None:
                    if f.seq == s["last_seq"]:
                        s["repeats"] += 1
                    elif f.seq < s["last_seq"]:
                        s["out_of_order"] += 1
                if s["first_seq"] is None:
                    s["first_seq"] = f.seq
                    first_at[arm] = time.monotonic()
                s["last_seq"] = f.seq
                last_at[arm] = time.monotonic()
                s["frames"] += 1
                s["phase"] = PHASES[f.phase] if f.phase < len(PHASES) else f.phase
                s["version"] = f.version
                s["arm"] = f.arm
        if not got:
            time.sleep(0.0002)  # the frames come at 1 kHz: look again soon
    for arm in args.arms:
        s = stats[arm]
        span = (last_at.get(arm, 0) - first_at.get(arm, 0)) or float("nan")
        published = (s["last_seq"] - s["first_seq"] + 1) if s["first_seq"] is not None else 0
        s["rate_hz"] = (published - 1) / span if published > 1 else 0.0
        s["published"] = published
        if args.json:
            print(json.dumps({"arm": arm, **s}))
        else:
            print(f"arm {arm}: {s['frames']} frames of {published} published ({s['rate_hz']:.0f} Hz), seq {s['first_seq']}..{s['last_seq']}, phase {s['phase']}")


if __name__ == "__main__":
    main()
