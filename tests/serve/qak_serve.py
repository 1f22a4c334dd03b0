#!/usr/bin/env python3
"""`cargotwin serve --system qak:HOST:PORT` with the reference external system attached over TCP
(`cargotwin qak-system`), checked through serve's HTTP API only.

usage: qak_serve.py CARGOTWIN SCENARIO OUTDIR [--timeout S]
It starts serve on the scenario at 1x with free ports (its HTTP port and the three QAK contexts,
read from what it prints), then qak-system pointed at those contexts, and polls GET /api/state until
every request of the scenario has ended and the robot is back at HOME with nothing moving. serve
runs a scenario open-ended and judges no expectation itself, so the scenario's request and final
expectations are checked here against the state (the verdict the same scenario gets from `run`);
then GET /api/log.jsonl must hold the wire's entries (the load_product line out to the system, the
loadedProduct and loadRefused lines in, a connection opened on each of the twin's contexts) beside
the bus messages. Exit 0 when every check holds.
"""
import json
import os
import re
import signal
import socket
import subprocess
import sys
import time
import urllib.request

failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.read().decode("utf-8", "replace")


def main():
    a = sys.argv[1:]
    if len(a) < 3:
        print(__doc__)
        return 2
    # absolute: serve runs in OUTDIR (its what-ifs write under the working folder)
    cargotwin, scen, out = (os.path.abspath(x) for x in a[:3])
    timeout = float(a[a.index("--timeout") + 1]) if "--timeout" in a else 150
    os.makedirs(out, exist_ok=True)
    sc = json.load(open(scen))
    sysport = free_port()
    cmd = [cargotwin, "serve", scen, "--port", "0", "--speed", "1", "--no-camera", "--out", os.path.join(out, "session"),
           "--system", "qak:127.0.0.1:%d" % sysport, "--port-basicrobot", "0", "--port-productservice", "0", "--port-devices", "0"]
    srv = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=out)
    qs = None
    try:
        ports, base = {}, None
        while len(ports) < 3 or base is None:
            line = srv.stdout.readline()
            if not line:
                check(False, "serve printed its contexts and its address before ending (exit %s)" % srv.wait())
                return 1
            m = re.match(r"^cargotwin: qak: listening (\w+) ([\w.]+):(\d+)", line)
            if m:
                ports[m.group(1)] = "%s:%s" % (m.group(2), m.group(3))
            m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
            if m:
                base = "http://127.0.0.1:%s" % m.group(1)
        log = open(os.path.join(out, "qak-system.log"), "w")
        qs = subprocess.Popen([cargotwin, "qak-system", "--port", str(sysport), "--basicrobot", ports["basicrobot"], "--productservice",
                               ports["productservice"], "--devices", ports["devices"], "--layout", sc.get("layout", "tf25")],
                              stdout=subprocess.DEVNULL, stderr=log)
        nreq = sum(1 for x in sc["timeline"] if x["do"] == "request_load")
        w0 = time.time()
        st, home_since = None, None
        while time.time() - w0 < timeout:
            st = json.loads(get(base + "/api/state"))
            ended = len(st["requests"]) == nreq and all(r["outcome"] != "pending" for r in st["requests"])
            home = st["robot"]["cell"] == [0, 0] and st["robot"]["speed_mps"] < 0.01 and st["robot"]["task"] in ("idle", "")
            if ended and home:
                home_since = home_since or time.time()
                if time.time() - home_since > 1.5:
                    break
            else:
                home_since = None
            time.sleep(0.5)
        wall = time.time() - w0
        check(st is not None and home_since is not None, "the session's requests ended and the robot is at HOME, at rest (t=%s s, %.0f s wall)" %
              (st and st["t"], wall))
        # the scenario's expectations, against serve's state
        by_pid = {r["pid"]: r for r in (st or {}).get("requests", [])}
        acts = {x.get("id"): x for x in sc["timeline"]}
        for e in sc["expect"]:
            if "request" in e:
                r = by_pid.get(acts[e["request"]]["pid"], {})
                good = r.get("outcome") == e["outcome"] and ("reason" not in e or r.get("reason") == e["reason"]) and \
                    ("slot" not in e or r.get("slot") == e["slot"])
                check(good, "request %s: %s %s %s (serve says %r)" % (e["request"], e["outcome"], e.get("reason", ""), e.get("slot", ""), r))
            elif "final" in e:
                f = e["final"]
                slots = {s["name"]: s["pid"] for s in st["slots"]}
                for name, pid in f.get("slots", {}).items():
                    check(slots.get(name) == pid, "final: %s holds %r (serve says %r)" % (name, pid, slots.get(name)))
                if "load_kg" in f:
                    check(abs(st["load_kg"] - f["load_kg"]) < 1e-3, "final: load %s kg (serve says %s)" % (f["load_kg"], st["load_kg"]))
                if "robot_cell" in f:
                    check(st["robot"]["cell"] == f["robot_cell"], "final: robot at %r (serve says %r)" % (f["robot_cell"], st["robot"]["cell"]))
        check(st is not None and st["violations_total"] == 0, "no invariant violated (%s)" % (st and st["violations"]))
        # the session's log: the bus messages and the wire's entries
        lines = [json.loads(x) for x in get(base + "/api/log.jsonl").splitlines() if x.strip()]
        wire = [x for x in lines if "event" in x]
        bus = [x for x in lines if "event" not in x and "reset" not in x]
        print("log.jsonl: %d lines, %d wire entries" % (len(lines), len(wire)))
        check(any(x.get("id") == "loadedProduct" for x in bus), "log.jsonl: the bus's loadedProduct reply")
        check(any(x["event"] == "wire_out" and x["context"] == "system" and "msg(load_product,request,testactor,cargoservice,product(10)" in x["line"]
                  for x in wire), "log.jsonl: the load_product line out to the system")
        check(any(x["event"] == "wire_in" and "msg(loadedProduct,reply," in x["line"] and "slot(SLOT1)" in x["line"] for x in wire),
              "log.jsonl: the loadedProduct line in")
        check(any(x["event"] == "wire_in" and "msg(loadRefused,reply," in x["line"] and "refused(unknown_product)" in x["line"] for x in wire),
              "log.jsonl: the loadRefused line in")
        check(any(x["event"] == "wire_in" and x["context"] == "basicrobot" and "moverobot" in x["line"] for x in wire),
              "log.jsonl: the system's moverobot on the basicrobot context")
        for c in ("basicrobot", "productservice", "devices"):
            check(any(x["event"] == "wire_opened" and x["context"] == c for x in wire), "log.jsonl: a connection opened on " + c)
        check(all("t" in x and "wall_us" in x and "conn" in x for x in wire), "log.jsonl: every wire entry has t, wall_us, conn")
    finally:
        for p in (qs, srv):
            if p and p.poll() is None:
                p.send_signal(signal.SIGTERM)
                try:
                    p.wait(timeout=20)
                except subprocess.TimeoutExpired:
                    p.kill()
    if failures:
        print("%d check(s) failed" % len(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
