#!/usr/bin/env python3
"""A `vinebank bench plan` sweep on a Ray cluster (pip install ray==2.61.0).

    python3 examples/python/ray_sweep.py --vinebank PATH --out DIR [--address HOST:PORT | --local-cluster N]
        [--parts N] [--json] -- BENCH-PLAN-ARGS...

Splits the sweep that `vinebank bench plan BENCH-PLAN-ARGS` would run into
parts (`--shard I/N`, default: one per CPU of the cluster), submits one Ray
task per part (each runs the `vinebank` binary with `--jobs 1` on the CPU
Ray gives it), writes each part's rows to DIR/part-I.csv, joins them with
`vinebank bench plan --merge` into DIR/merged.csv and prints the sweep's
table (`--json`: as JSON).

Every node must have the same build of `vinebank` at PATH (and the config
files the arguments name, at the same paths). Each task checks the binary's
SHA-256 against the driver's and refuses another build: a run's rows are a
function of its parameters only on one build, since another compiler,
optimisation level or target CPU may contract a multiply-add (FMA) or call
another sin/cos, and a last-bit difference in one step grows, over a
harvest, into another pick order and other rows.

`--address` joins a running cluster (default: the RAY_ADDRESS environment
variable). `--local-cluster N` starts a throwaway cluster of N nodes of one
CPU each on this machine for the sweep and stops it afterwards (in a
network namespace with only a loopback interface, the tests' way, Ray stays
on 127.0.0.1). Ray's token authentication is on: a cluster started here gets
a fresh token (RAY_AUTH_TOKEN); to join another cluster, set RAY_AUTH_TOKEN
or RAY_AUTH_TOKEN_PATH as its operator says.
"""

import argparse
import hashlib
import os
import secrets
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import time

# The driver sets these itself for every part.
OWN_FLAGS = ("--shard", "--csv", "--jobs", "--merge", "--resume", "--rrd", "--json")


def sha256(path: str) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def run_part(exe: str, digest: str, plan_args: list, part: int, parts: int):
    """One part of the sweep on the node Ray chose: (its node, its CSV text)."""
    import ray

    host = f"node {ray.get_runtime_context().get_node_id()[:8]} (host {socket.gethostname()})"
    if not os.path.isfile(exe):
        raise RuntimeError(f"{host}: no vinebank binary at {exe}")
    if sha256(exe) != digest:
        raise RuntimeError(f"{host}: {exe} is another build than the driver's (SHA-256 differs): its rows would not be comparable")
    with tempfile.TemporaryDirectory(prefix="vinebank-part-") as d:
        csv = os.path.join(d, "part.csv")
        cmd = [exe, "bench", "plan", *plan_args, "--shard", f"{part}/{parts}", "--jobs", "1", "--csv", csv]
        out = subprocess.run(cmd, capture_output=True, text=True)
        if out.returncode != 0:
            raise RuntimeError(f"{host}: part {part}/{parts} failed ({' '.join(cmd)}):\n{out.stderr}")
        with open(csv) as f:
            return host, f.read()


def free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


class LocalCluster:
    """N Ray nodes of one CPU each on this machine, each a `ray start --block`
    child (its own session), stopped with SIGTERM (then SIGKILL) at the end."""

    def __init__(self, nodes: int, logs: str):
        os.environ.setdefault("RAY_AUTH_TOKEN", secrets.token_hex(32))
        self.nodes = []
        self.gcs = free_port()
        self.address = f"127.0.0.1:{self.gcs}"
        self.temp = tempfile.mkdtemp(prefix="vbray-")
        try:
            self._start(["--head", f"--port={self.gcs}", "--include-dashboard=false", f"--temp-dir={self.temp}"], logs)
            self._wait_for_gcs()
            for _ in range(nodes - 1):
                self._start([f"--address={self.address}"], logs)
        except BaseException:
            self.stop()
            raise

    def _start(self, role: list, logs: str):
        # Every port of its own, free now (two nodes on one machine would clash on Ray's fixed defaults).
        ports = []
        for flag in ("--node-manager-port", "--object-manager-port", "--runtime-env-agent-port",
                     "--dashboard-agent-grpc-port", "--dashboard-agent-listen-port", "--metrics-export-port"):
            ports.append(f"{flag}={free_port()}")
        log = open(os.path.join(logs, f"ray-node-{len(self.nodes)}.log"), "w")
        cmd = ["ray", "start", "--block", "--num-cpus=1", "--object-store-memory=80000000", "--disable-usage-stats", *ports, *role]
        self.nodes.append(subprocess.Popen(cmd, stdout=log, stderr=subprocess.STDOUT, start_new_session=True))

    def _wait_for_gcs(self):
        deadline = time.monotonic() + 60
        while time.monotonic() < deadline:
            if self.nodes[0].poll() is not None:
                raise RuntimeError("the Ray head node exited at start (see its log)")
            try:
                socket.create_connection(("127.0.0.1", self.gcs), 0.5).close()
                return
            except OSError:
                time.sleep(0.2)
        raise RuntimeError("the Ray head node's GCS did not listen within 60 s")

    def stop(self):
        for p in reversed(self.nodes):
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        for p in reversed(self.nodes):
            try:
                p.wait(30)
            except subprocess.TimeoutExpired:
                os.killpg(p.pid, signal.SIGKILL)
                p.wait()
        # The session's sockets and logs (the nodes' own logs stay in --out).
        shutil.rmtree(self.temp, ignore_errors=True)


def main() -> int:
    argv = sys.argv[1:]
    plan_args = argv[argv.index("--") + 1:] if "--" in argv else []
    ours = argv[: argv.index("--")] if "--" in argv else argv
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--vinebank", required=True, help="the vinebank binary, at this path on every node")
    p.add_argument("--out", required=True, help="directory for the parts' CSVs and merged.csv")
    p.add_argument("--address", default=None, help="a running cluster (default: RAY_ADDRESS)")
    p.add_argument("--local-cluster", type=int, default=0, metavar="N", help="start N nodes here for the sweep")
    p.add_argument("--parts", type=int, default=0, help="parts (default: the cluster's CPUs)")
    p.add_argument("--json", action="store_true", help="the table as JSON")
    args = p.parse_args(ours)
    for a in plan_args:
        if a.split("=")[0] in OWN_FLAGS:
            p.error(f"{a}: the driver sets {', '.join(OWN_FLAGS)} itself")
    exe = os.path.abspath(args.vinebank)
    os.makedirs(args.out, exist_ok=True)

    import ray

    cluster = LocalCluster(args.local_cluster, args.out) if args.local_cluster > 0 else None
    try:
        ray.init(address=cluster.address if cluster else args.address, logging_level="WARNING", log_to_driver=False)
        if cluster:
            deadline = time.monotonic() + 120
            while sum(1 for n in ray.nodes() if n["Alive"]) < args.local_cluster:
                if time.monotonic() > deadline:
                    raise RuntimeError(f"{args.local_cluster} Ray nodes did not join within 120 s")
                time.sleep(0.2)
        parts = args.parts or max(1, int(ray.cluster_resources().get("CPU", 1)))
        digest = sha256(exe)
        task = ray.remote(num_cpus=1)(run_part)
        started = time.monotonic()
        results = ray.get([task.remote(exe, digest, plan_args, i, parts) for i in range(1, parts + 1)])
        wall_s = time.monotonic() - started
        nodes = sum(1 for n in ray.nodes() if n["Alive"])
        ray.shutdown()
    finally:
        if cluster:
            cluster.stop()
    files = []
    for i, (host, text) in enumerate(results, start=1):
        path = os.path.join(args.out, f"part-{i}.csv")
        with open(path, "w") as f:
            f.write(text)
        files.append(path)
        print(f"part {i}/{parts}: {max(0, text.count(chr(10)) - 1)} runs on {host}", file=sys.stderr)
    print(f"{parts} parts on {nodes} Ray nodes in {wall_s:.1f} s", file=sys.stderr)
    merged = os.path.join(args.out, "merged.csv")
    if os.path.exists(merged):
        os.remove(merged)
    cmd = [exe, "bench", "plan", "--merge", *files, "--csv", merged] + (["--json"] if args.json else [])
    return subprocess.run(cmd).returncode


if __name__ == "__main__":
    sys.exit(main())
