#!/usr/bin/env python3
"""A Python client of a running vinebank bank (pip install eclipse-zenoh==1.10.0).

    python3 examples/python/bank_client.py status [--arm ID]
    python3 examples/python/bank_client.py detect ID X Y Z [ID X Y Z ...]

`status` prints the coordinator's (or one arm's) JSON status; `detect`
publishes apple detections as JSON (platform frame, metres) that the
coordinator assigns and the arms pick. Options: --bank (default bank-4),
--router (default tcp/127.0.0.1:7447).
"""

import argparse
import json
import sys

import zenoh


def open_session(router: str) -> zenoh.Session:
    conf = zenoh.Config()
    conf.insert_json5("mode", '"client"')
    conf.insert_json5("connect/endpoints", json.dumps([router]))
    conf.insert_json5("scouting/multicast/enabled", "false")
    return zenoh.open(conf)


def status(session: zenoh.Session, bank: str, arm) -> int:
    key = f"vinebank/{bank}/arm/{arm}/status" if arm is not None else f"vinebank/{bank}/coordinator/status"
    for reply in session.get(key, timeout=3.0):
        if reply.ok is not None:
            print(json.dumps(json.loads(reply.ok.payload.to_string()), indent=2))
            return 0
    print(f"no answer on {key}", file=sys.stderr)
    return 1


def detect(session: zenoh.Session, bank: str, values) -> int:
    if len(values) % 4 != 0 or not values:
        print("detect needs ID X Y Z groups", file=sys.stderr)
        return 2
    apples = [
        {"id": int(values[i]), "x": float(values[i + 1]), "y": float(values[i + 2]), "z": float(values[i + 3])}
        for i in range(0, len(values), 4)
    ]
    key = f"vinebank/{bank}/detections"
    # BLOCK, not Zenoh's default DROP: a message that does not drain from
    # this session's queue within 50 ms (a large batch) is otherwise dropped
    # here, silently, and nobody downstream can count it.
    publisher = session.declare_publisher(
        key, encoding=zenoh.Encoding.APPLICATION_JSON, congestion_control=zenoh.CongestionControl.BLOCK
    )
    # A put before the coordinator's subscription is known here would be lost.
    for _ in range(300):
        if publisher.matching_status.matching:
            break
        __import__("time").sleep(0.01)
    publisher.put(json.dumps(apples))
    print(f"published {len(apples)} detections on {key}")
    return 0


def main() -> int:
    p = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("--bank", default="bank-4")
    p.add_argument("--router", default="tcp/127.0.0.1:7447")
    sub = p.add_subparsers(dest="command", required=True)
    s = sub.add_parser("status")
    s.add_argument("--arm", type=int)
    d = sub.add_parser("detect")
    d.add_argument("values", nargs="+")
    args = p.parse_args()
    with open_session(args.router) as session:
        if args.command == "status":
            return status(session, args.bank, args.arm)
        return detect(session, args.bank, args.values)


if __name__ == "__main__":
    sys.exit(main())
