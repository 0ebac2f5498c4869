#!/usr/bin/env python3
"""Checks an access-control configuration laid out as config/secure/ is
(router.json5, credentials.txt, <kind>.json5) with the Python Zenoh client
(pip install eclipse-zenoh==1.10.0). The tests run it on config/secure/
(tests/faults.rs); a deployer runs it on their copy before rolling it out.

Opens a router in this process from router.json5 (free port, absolute
dictionary_file), then one client per credential from its own JSON5 file,
and checks who can open a session and which messages get through.
Then it reruns a small scenario with each message kind removed from the
router's egress rule "deliver", to show which egress kinds are needed.

    python3 deploy/check_acl.py [--dir CONFIG_DIR] [-v]

CONFIG_DIR defaults to config/secure/ beside this folder. Its files must
keep the example's bank name (vinebank/secure) and arms 1-3.

Exit status 0 when every check passes. ZENOH log: RUST_LOG=...
(e.g. RUST_LOG=zenoh::net::routing::interceptor=trace shows ACL decisions).
"""

import copy
import json
import os
import socket
import sys
import threading
import time

import zenoh

def config_dir():
    args = sys.argv[1:]
    if "--dir" in args:
        i = args.index("--dir")
        if i + 1 >= len(args):
            sys.exit("--dir needs a folder")
        return os.path.abspath(args[i + 1])
    return os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "config", "secure")


HERE = config_dir()
P = "vinebank/secure"
KINDS = ["coordinator", "agent-1", "agent-2", "agent-3", "gateway-a", "gateway-c", "gateway", "scene", "vision", "operator"]
VERBOSE = "-v" in sys.argv
SETTLE = 5.0  # s at most for declarations to reach the router (waited for, not slept)
QUIET = 0.3  # s to wait after a positive control arrived before asserting a negative

results = []


def check(name, ok, detail=""):
    results.append((name, bool(ok), detail))
    print(f"{'PASS' if ok else 'FAIL'}  {name}" + (f"  -- {detail}" if detail else ""), flush=True)


def free_port():
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def router_config(port, acl_edit=None):
    # What the bank's [zenoh] section gives a router; the file adds auth and ACL.
    conf = zenoh.Config.from_file(os.path.join(HERE, "router.json5"))
    conf.insert_json5("mode", '"router"')
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("listen/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    conf.insert_json5("transport/auth/usrpwd/dictionary_file", json.dumps(os.path.join(HERE, "credentials.txt")))
    if acl_edit is not None:
        acl = json.loads(conf.get_json("access_control"))
        acl_edit(acl)
        conf.insert_json5("access_control", json.dumps(acl))
    return conf


def client_config(port, kind=None, user=None, password=None):
    if kind is None:
        conf = zenoh.Config()
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("scouting/multicast/enabled", "false")
    else:
        # What the bank's [zenoh] section gives a client; the file adds its credentials.
        conf = zenoh.Config.from_file(os.path.join(HERE, f"{kind}.json5"))
        conf.insert_json5("mode", '"client"')
        conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("connect/endpoints", json.dumps([f"tcp/127.0.0.1:{port}"]))
    if user is not None:
        conf.insert_json5("transport/auth/usrpwd/user", json.dumps(user))
    if password is not None:
        conf.insert_json5("transport/auth/usrpwd/password", json.dumps(password))
    return conf


class Bank:
    """A router from router.json5 and the clients opened on it."""

    def __init__(self, acl_edit=None):
        self.port = free_port()
        self.router = zenoh.open(router_config(self.port, acl_edit))
        self.sessions = {}
        self.keep = []  # declared entities, kept alive until close

    def open(self, kind):
        s = zenoh.open(client_config(self.port, kind))
        self.sessions[kind] = s
        return s

    def __getitem__(self, kind):
        return self.sessions[kind]

    def close(self):
        self.keep.clear()
        for s in self.sessions.values():
            s.close()
        self.router.close()


class Inbox:
    """Collects (key, payload, kind) of the samples a callback hears."""

    def __init__(self):
        self.items = []
        self.cv = threading.Condition()

    def __call__(self, sample):
        payload = sample.payload.to_string() if sample.payload is not None else ""
        with self.cv:
            self.items.append((str(sample.key_expr), payload, str(sample.kind).split(".")[-1]))
            self.cv.notify_all()

    def has(self, key=None, payload=None, kind=None):
        with self.cv:
            return any(
                (key is None or k == key) and (payload is None or p == payload) and (kind is None or sk == kind)
                for k, p, sk in self.items
            )

    def wait(self, timeout=2.0, **match):
        deadline = time.monotonic() + timeout
        with self.cv:
            while True:
                if any(
                    all(v is None or v == got for v, got in zip((match.get("key"), match.get("payload"), match.get("kind")), item))
                    for item in self.items
                ):
                    return True
                left = deadline - time.monotonic()
                if left <= 0:
                    return False
                self.cv.wait(left)

    def payloads(self):
        with self.cv:
            return [p for _, p, _ in self.items]


def matching(pub):
    ms = pub.matching_status
    return getattr(ms, "matching", ms)


def put(bank, session, key, payload, wait_match=1.0):
    """Puts once through a declared publisher after waiting (bounded) for a
    matching subscriber; returns whether the publisher saw one."""
    pub = session.declare_publisher(key)
    deadline = time.monotonic() + wait_match
    while not matching(pub) and time.monotonic() < deadline:
        time.sleep(0.005)
    m = matching(pub)
    pub.put(payload)  # never raises for an ACL denial: the router drops it
    bank.keep.append(pub)
    return m


def get(session, selector, timeout=1.0):
    t0 = time.monotonic()
    out = []
    for r in session.get(selector, timeout=timeout):
        if r.ok is not None:
            out.append((str(r.ok.key_expr), r.ok.payload.to_string()))
        else:
            out.append(("ERR", r.err.payload.to_string()))
    return out, time.monotonic() - t0


# ---------------------------------------------------------------------------
def check_authentication():
    port = free_port()
    router = zenoh.open(router_config(port))
    try:
        cases = [
            ("(a) no credentials cannot open a session", dict(kind=None)),
            ("(a) wrong password cannot open a session", dict(kind="agent-1", password="not-the-password")),
            ("(a) unknown user cannot open a session", dict(kind="agent-1", user="mallory")),
        ]
        for name, kw in cases:
            t0 = time.monotonic()
            try:
                s = zenoh.open(client_config(port, **kw))
            except Exception as e:  # noqa: BLE001
                check(name, True, f"zenoh.open raised {type(e).__name__} after {time.monotonic() - t0:.3f} s: {str(e).strip()}")
            else:
                s.close()
                check(name, False, "session opened")
        opened = []
        for kind in KINDS:
            try:
                s = zenoh.open(client_config(port, kind))
                opened.append(kind)
                s.close()
            except Exception as e:  # noqa: BLE001
                check(f"(a) {kind} opens with its credentials", False, str(e))
        check("(a) every credential in credentials.txt opens a session", len(opened) == len(KINDS), ", ".join(opened))
    finally:
        router.close()


def check_policy():
    bank = Bank()
    try:
        for kind in KINDS:
            bank.open(kind)
        co, a1, a2, gw, sc, vi, op = (bank[k] for k in ["coordinator", "agent-1", "agent-2", "gateway-a", "scene", "vision", "operator"])
        keep = bank.keep

        # Subscribers, as the vinebank processes declare them.
        co_in, a1_in, a2_in, sc_in = Inbox(), Inbox(), Inbox(), Inbox()
        for leaf in ["arm/*/state", "arm/*/outcome", "arm/*/heartbeat", "detections", "platform", "estop", "estop/release"]:
            keep.append(co.declare_subscriber(f"{P}/{leaf}", co_in))
        co_remote = Inbox()  # as vinebank should subscribe to releases: remote origin only
        keep.append(co.declare_subscriber(f"{P}/estop/release", co_remote, allowed_origin=zenoh.Locality.REMOTE))
        for leaf in ["arm/1/assignment", "estop/**", "platform", "coordinator/heartbeat", "scene/apples"]:
            keep.append(a1.declare_subscriber(f"{P}/{leaf}", a1_in))
        for leaf in ["arm/2/assignment", "estop/**"]:
            keep.append(a2.declare_subscriber(f"{P}/{leaf}", a2_in))
        for leaf in ["platform/command", "arm/*/outcome", "detections", "estop/**"]:
            keep.append(sc.declare_subscriber(f"{P}/{leaf}", sc_in))
        # Subscriptions the ACL must refuse (read control is declare_subscriber ingress).
        a1_spy, vi_spy = Inbox(), Inbox()
        keep.append(a1.declare_subscriber(f"{P}/arm/2/assignment", a1_spy))
        keep.append(vi.declare_subscriber(f"{P}/arm/*/assignment", vi_spy))

        # Queryables: agent-1 replies with its concrete key; agent-2 replies
        # with the query's key, as vinebank's ZenohTransport does
        # (q.reply(q.key_expr().clone(), ..)).
        keep.append(a1.declare_queryable(f"{P}/arm/1/status", lambda q: q.reply(f"{P}/arm/1/status", "status-1")))
        keep.append(a2.declare_queryable(f"{P}/arm/2/status", lambda q: q.reply(q.key_expr, "status-2")))
        keep.append(gw.declare_queryable(f"{P}/arm/3/status", lambda q: q.reply(f"{P}/arm/3/status", "status-3")))
        keep.append(co.declare_queryable(f"{P}/coordinator/status", lambda q: q.reply(f"{P}/coordinator/status", "status-co")))
        sync_key = f"{P}/_sync/{a1.zid()}"
        keep.append(a1.declare_queryable(sync_key, lambda q: q.reply(q.key_expr, b"")))

        # Liveliness.
        co_live, vi_live = Inbox(), Inbox()
        keep.append(co.liveliness().declare_subscriber(f"{P}/alive/**", co_live, history=True))
        keep.append(vi.liveliness().declare_subscriber(f"{P}/alive/**", vi_live, history=True))
        tok_a1 = a1.liveliness().declare_token(f"{P}/alive/arm/1")
        tok_a2 = a2.liveliness().declare_token(f"{P}/alive/arm/2")
        tok_gw = gw.liveliness().declare_token(f"{P}/alive/arm/3")
        tok_co = co.liveliness().declare_token(f"{P}/alive/coordinator")
        tok_spoof_a1 = a1.liveliness().declare_token(f"{P}/alive/arm/9")  # agent-1 posing as arm 9
        tok_spoof_vi = vi.liveliness().declare_token(f"{P}/alive/arm/8")  # vision posing as arm 8
        keep += [tok_a1, tok_gw, tok_co, tok_spoof_a1, tok_spoof_vi]
        # A session's declarations reach the router in order: once its last
        # token is seen, its subscribers and queryables are known there.
        for who in ["arm/1", "arm/2", "arm/3", "coordinator"]:
            if not co_live.wait(key=f"{P}/alive/{who}", timeout=SETTLE):
                check(f"(e) the token alive/{who} reaches the coordinator", False, "not seen: later checks may fail for that reason")

        # (b) detections ------------------------------------------------
        m = put(bank, vi, f"{P}/detections", "det-vision")
        check("(b) vision's detections reach the coordinator", co_in.wait(key=f"{P}/detections", payload="det-vision"), f"publisher matching={m}")
        put(bank, sc, f"{P}/detections", "det-scene")
        check("(b) scene's detections reach the coordinator", co_in.wait(payload="det-scene"))

        # (c) assignments -----------------------------------------------
        m_forged = put(bank, vi, f"{P}/arm/1/assignment", "forged-by-vision")
        put(bank, a2, f"{P}/arm/1/assignment", "forged-by-agent-2")
        put(bank, co, f"{P}/arm/1/assignment", "real-from-coordinator")
        got_real = a1_in.wait(payload="real-from-coordinator")
        time.sleep(QUIET)
        check("(c) the coordinator's assignment reaches agent 1", got_real)
        check(
            "(c) vision's put on arm/1/assignment does not reach agent 1",
            got_real and not a1_in.has(payload="forged-by-vision"),
            f"vision's publisher saw matching={m_forged}, put() returned normally: dropped silently at the router",
        )
        check("(c) agent 2's put on arm/1/assignment does not reach agent 1", got_real and not a1_in.has(payload="forged-by-agent-2"))

        # (d) per-arm publishing ----------------------------------------
        put(bank, a1, f"{P}/arm/1/state", "state-1")
        put(bank, a1, f"{P}/arm/2/state", "state-2-forged-by-agent-1")
        put(bank, a2, f"{P}/arm/2/state", "state-2")
        ok1 = co_in.wait(key=f"{P}/arm/1/state", payload="state-1")
        ok2 = co_in.wait(key=f"{P}/arm/2/state", payload="state-2")
        time.sleep(QUIET)
        check("(d) agent 1's arm/1/state reaches the coordinator (arm/*/state)", ok1)
        check("(d) agent 1's put on arm/2/state does not", ok2 and not co_in.has(payload="state-2-forged-by-agent-1"), "agent 2's own arm/2/state did")
        put(bank, co, f"{P}/arm/2/assignment", "assign-2")
        ok = a2_in.wait(payload="assign-2")
        time.sleep(QUIET)
        check("(d) agent 1 cannot subscribe to arm/2/assignment", ok and not a1_spy.has(), f"agent 2 got it; agent 1's spy got {a1_spy.payloads()}")
        heard = [p for p in vi_spy.payloads() if "by-vision" not in p]
        check("(c) vision cannot subscribe to arm/*/assignment (hears no other session's assignment)", ok and not heard, f"vision's spy got {vi_spy.payloads()}")
        check(
            "NOTE a session hears its OWN puts on its own subscribers whatever the ACL (no router involved)",
            vi_spy.has(payload="forged-by-vision"),
            "vision's denied put on arm/1/assignment reached vision's own arm/*/assignment subscriber",
        )
        # gateway of host A: arms 1..3 only
        put(bank, gw, f"{P}/arm/3/state", "state-3-gw")
        put(bank, gw, f"{P}/arm/4/state", "state-4-forged-by-gw")
        put(bank, gw, f"{P}/arm/1/assignment", "assign-1-forged-by-gw")
        put(bank, co, f"{P}/arm/1/assignment", "assign-1-again")
        ok = co_in.wait(payload="state-3-gw") and a1_in.wait(payload="assign-1-again")
        time.sleep(QUIET)
        check("(d) gateway-a's arm/3/state reaches the coordinator", ok)
        check("(d) gateway-a's put on arm/4/state does not", ok and not co_in.has(payload="state-4-forged-by-gw"))
        check("(d) gateway-a's put on arm/1/assignment does not reach agent 1", ok and not a1_in.has(payload="assign-1-forged-by-gw"))
        # gateway of the coordinator's host: the coordinator's and vision's keys, no arm's
        gc = bank["gateway-c"]
        put(bank, gc, f"{P}/arm/1/assignment", "assign-1-gc")
        put(bank, gc, f"{P}/detections", "det-gc")
        put(bank, gc, f"{P}/arm/1/state", "state-1-forged-by-gc")
        put(bank, a1, f"{P}/arm/1/state", "state-1-again")
        ok = a1_in.wait(payload="assign-1-gc") and co_in.wait(payload="det-gc") and co_in.wait(payload="state-1-again")
        time.sleep(QUIET)
        check("(d) gateway-c's assignment reaches agent 1 and its detections the coordinator", ok)
        check("(d) gateway-c's put on arm/1/state does not reach the coordinator", ok and not co_in.has(payload="state-1-forged-by-gc"))

        # platform / scene ---------------------------------------------
        put(bank, vi, f"{P}/platform", "odo-forged-by-vision")
        put(bank, sc, f"{P}/platform", "odo-scene")
        put(bank, co, f"{P}/platform/command", "cmd-coordinator")
        put(bank, sc, f"{P}/scene/apples", "apples")
        ok = a1_in.wait(payload="odo-scene") and co_in.wait(payload="odo-scene") and sc_in.wait(payload="cmd-coordinator") and a1_in.wait(payload="apples")
        time.sleep(QUIET)
        check("scene's platform and scene/apples reach agent 1 and the coordinator; coordinator's platform/command reaches the scene", ok)
        check("vision's put on platform does not reach anyone", ok and not a1_in.has(payload="odo-forged-by-vision") and not co_in.has(payload="odo-forged-by-vision"))

        # (e) emergency stop --------------------------------------------
        put(bank, vi, f"{P}/estop", "engage-vision")
        ok = a1_in.wait(key=f"{P}/estop", payload="engage-vision") and a2_in.wait(payload="engage-vision") and co_in.wait(payload="engage-vision")
        check("(e) vision's ENGAGE (estop) reaches agents 1, 2 and the coordinator", ok)
        put(bank, a1, f"{P}/estop", "engage-agent-1")
        check("(e) agent 1's ENGAGE reaches agent 2", a2_in.wait(payload="engage-agent-1"))
        for who in ["vision", "coordinator", "agent-1", "gateway-a", "scene"]:
            put(bank, bank[who], f"{P}/estop/release", f"release-by-{who}")
        put(bank, op, f"{P}/estop/release", "release-by-operator")
        ok = (
            a1_in.wait(key=f"{P}/estop/release", payload="release-by-operator")
            and a2_in.wait(payload="release-by-operator")
            and co_in.wait(key=f"{P}/estop/release", payload="release-by-operator")
        )
        time.sleep(QUIET)
        check("(e) the operator's RELEASE (estop/release) reaches agents 1, 2 and the coordinator", ok)
        leaked = sorted(
            f"{p} -> {owner}"
            for owner, inbox in (("agent-1", a1_in), ("agent-2", a2_in), ("coordinator", co_in), ("scene", sc_in))
            for p in inbox.payloads()
            if p.startswith("release-by-") and p not in ("release-by-operator", f"release-by-{owner}")
        )
        check("(e) nobody else's release reaches any other session", ok and not leaked, f"leaked: {leaked}" if leaked else "vision, coordinator, agent-1, gateway-a, scene tried")
        check(
            "NOTE the coordinator's own (denied) release reached its own estop/release subscriber (session-local)",
            co_in.has(payload="release-by-coordinator"),
            "ACL cannot stop this: subscribe to estop/release with allowed_origin=Remote",
        )
        check(
            "(e) a Remote-origin subscriber of the coordinator hears the operator's release only",
            co_remote.payloads() == ["release-by-operator"],
            f"{co_remote.payloads()}",
        )

        # (f) status queries --------------------------------------------
        for who in ["vision", "operator"]:
            s = bank[who]
            r1, _ = get(s, f"{P}/arm/1/status")
            rc, _ = get(s, f"{P}/coordinator/status")
            check(f"(f) {who}: get arm/1/status and coordinator/status answer", r1 == [(f"{P}/arm/1/status", "status-1")] and rc == [(f"{P}/coordinator/status", "status-co")], f"{r1} {rc}")
            rw, dt = get(s, f"{P}/arm/*/status")
            check(f"(f) {who}: get arm/*/status", {k for k, _ in rw} >= {f"{P}/arm/1/status", f"{P}/arm/3/status"}, f"{sorted(rw)} in {dt:.3f} s")
        r2, _ = get(vi, f"{P}/arm/2/status")
        check("(f) concrete get arm/2/status: reply keyed with q.key_expr is allowed", r2 == [(f"{P}/arm/2/status", "status-2")], f"{r2}")
        rw, _ = get(vi, f"{P}/arm/*/status")
        check(
            "(f) NOTE wildcard get arm/*/status: agent 2's reply keyed with the query's key (arm/*/status) is dropped",
            ("ERR" not in {k for k, _ in rw}) and all(p != "status-2" for _, p in rw),
            "an agent must reply on its own concrete key (arm/N/status) for wildcard queries",
        )
        rs, dt = get(sc, f"{P}/arm/1/status", timeout=2.0)
        check("(f) scene (no query right) gets no reply", rs == [], f"get ended after {dt:.3f} s with {rs}")
        rg, _ = get(co, f"{P}/arm/3/status")
        check("(f) coordinator: get arm/3/status answered by gateway-a", rg == [(f"{P}/arm/3/status", "status-3")], f"{rg}")
        rv, dt = get(vi, f"{P}/arm/1/assignment", timeout=1.0)
        check("(f) vision's get on a key it may not query gets nothing", rv == [], f"{rv} after {dt:.3f} s")
        rsync, _ = get(co, sync_key)
        check("sync: ZenohTransport's barrier query on _sync/<zid> is answered", len(rsync) == 1 and rsync[0][0] == sync_key, f"{rsync}")

        # (g) liveliness -------------------------------------------------
        ok = all(co_live.wait(key=f"{P}/alive/arm/{n}", kind="PUT") for n in (1, 2, 3))
        time.sleep(QUIET)
        check("(g) the coordinator's liveliness subscriber sees alive/arm/1, arm/2 (agents) and arm/3 (gateway-a)", ok, f"{co_live.items}")
        check("(g) agent 1's token on alive/arm/9 and vision's on alive/arm/8 are not seen", ok and not co_live.has(key=f"{P}/alive/arm/9") and not co_live.has(key=f"{P}/alive/arm/8"))
        tok_a2.undeclare()
        check("(g) agent 2's token undeclared: the coordinator sees DELETE", co_live.wait(key=f"{P}/alive/arm/2", kind="DELETE"))
        lg, _ = get(op.liveliness(), f"{P}/alive/**")
        check("(g) operator's liveliness get lists the live tokens", sorted(k for k, _ in lg) == sorted([f"{P}/alive/arm/1", f"{P}/alive/arm/3", f"{P}/alive/coordinator"]), f"{sorted(k for k, _ in lg)}")
        others = [i for i in vi_live.items if i[0] != f"{P}/alive/arm/8"]
        check("(g) vision (not an observer) sees no other session's token", not others, f"vision heard {vi_live.items} (arm/8 is its own token)")
        lv, dt = get(vi.liveliness(), f"{P}/alive/**", timeout=1.0)
        check("(g) vision's liveliness get returns no other session's token", [k for k, _ in lv if k != f"{P}/alive/arm/8"] == [], f"{lv} after {dt:.3f} s")
    finally:
        bank.close()


# ---------------------------------------------------------------------------
DELIVER_KINDS = ["put", "declare_subscriber", "query", "reply", "declare_queryable", "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]


def mini_scenario(acl_edit):
    """pub/sub, get, liveliness subscriber, liveliness get; what works."""
    bank = Bank(acl_edit)
    try:
        for k in ["coordinator", "agent-1", "vision", "operator"]:
            bank.open(k)
        co, a1, vi, op = bank["coordinator"], bank["agent-1"], bank["vision"], bank["operator"]
        inbox, live = Inbox(), Inbox()
        bank.keep.append(co.declare_subscriber(f"{P}/detections", inbox))
        bank.keep.append(a1.declare_queryable(f"{P}/arm/1/status", lambda q: q.reply(f"{P}/arm/1/status", "s1")))
        bank.keep.append(a1.liveliness().declare_token(f"{P}/alive/arm/1"))
        bank.keep.append(co.liveliness().declare_subscriber(f"{P}/alive/**", live, history=True))
        # Agent 1's token seen means its queryable is known (one session's
        # declarations arrive in order); with token egress removed it never
        # comes, and the scenario goes on after a second.
        live.wait(key=f"{P}/alive/arm/1", timeout=1.0)
        m = put(bank, vi, f"{P}/detections", "d")
        querier = vi.declare_querier(f"{P}/arm/1/status")
        bank.keep.append(querier)
        deadline = time.monotonic() + 1.0
        while not matching(querier) and time.monotonic() < deadline:
            time.sleep(0.005)
        res = {
            "matching": m,
            "q_matching": matching(querier),
            "pubsub": inbox.wait(payload="d", timeout=1.0),
            "get": get(vi, f"{P}/arm/1/status", timeout=1.0)[0] == [(f"{P}/arm/1/status", "s1")],
            "live_sub": live.wait(key=f"{P}/alive/arm/1", timeout=1.0),
            "live_get": [k for k, _ in get(op.liveliness(), f"{P}/alive/**", timeout=1.0)[0]] == [f"{P}/alive/arm/1"],
        }
        return res
    finally:
        bank.close()


def check_egress():
    def drop(kinds):
        def edit(acl):
            for r in acl["rules"]:
                if r["id"] == "deliver":
                    r["messages"] = [m for m in r["messages"] if m not in kinds]
                    if not r["messages"]:  # a rule needs a message: point it nowhere
                        r["messages"], r["key_exprs"] = ["put"], ["vinebank/nowhere"]

        return edit

    print("\negress kinds (rule 'deliver'): scenario results with one kind removed", flush=True)
    print(f"  {'removed':32} matching q_match pubsub get   live_sub live_get", flush=True)
    table = {}
    for removed in [None] + DELIVER_KINDS + ["ALL"]:
        kinds = DELIVER_KINDS if removed == "ALL" else ([] if removed is None else [removed])
        r = mini_scenario(drop(kinds))
        table[removed] = r
        print(f"  {str(removed or '(nothing: full config)'):32} {r['matching']!s:8} {r['q_matching']!s:7} {r['pubsub']!s:6} {r['get']!s:5} {r['live_sub']!s:8} {r['live_get']!s}", flush=True)
    full = table[None]
    check("(h) full config: pub/sub, get, liveliness subscriber and liveliness get all work", all(full.values()), f"{full}")
    needed = {
        "put": ["pubsub"],
        "declare_subscriber": ["matching", "pubsub"],
        "query": ["get"],
        "reply": ["get"],
        "declare_queryable": ["q_matching"],
        "liveliness_token": ["live_sub", "live_get"],
    }
    for kind, broken in needed.items():
        r = table[kind]
        check(f"(h) egress {kind} is needed ({' and '.join(broken)} fail without it)", not any(r[b] for b in broken), f"{r}")
    for kind in ["declare_liveliness_subscriber", "liveliness_query"]:
        r = table[kind]
        print(f"INFO  without egress {kind} (not needed between clients and one router; kept for router-to-router links): {r}", flush=True)


def main():
    try:
        from importlib.metadata import version

        ver = version("eclipse-zenoh")
    except Exception:  # noqa: BLE001
        ver = None
    print(f"eclipse-zenoh {ver or '(version unknown)'} from {os.path.dirname(zenoh.__file__)}", flush=True)
    zenoh.try_init_log_from_env()
    check_authentication()
    check_policy()
    check_egress()
    failed = [n for n, ok, _ in results if not ok]
    print(f"\n{len(results) - len(failed)}/{len(results)} checks passed", flush=True)
    if failed:
        print("FAILED:\n  " + "\n  ".join(failed), flush=True)
    return 1 if failed else 0


if __name__ == "__main__":
    sys.exit(main())
