#!/usr/bin/env python3
"""`cargotwin serve --system qak:HOST:PORT` with the reference external system attached over TCP
(`cargotwin qak-system`), checked through serve's HTTP API only.

usage: qak_serve.py CARGOTWIN SCENARIO OUTDIR [--profile FILE] [--mosquitto] [--timeout S]
It starts serve on the scenario at 1x with free ports (its HTTP port and the three QAK contexts,
read from what it prints), then qak-system pointed at those contexts, and polls GET /api/state until
every request of the scenario has ended and the robot is back at HOME with nothing moving. serve
runs a scenario open-ended and judges no expectation itself, so the scenario's request and final
expectations are checked here against the state (the verdict the same scenario gets from `run`);
then GET /api/log.jsonl must hold the wire's entries (the load_product line out to the system, the
loadedProduct and loadRefused lines in, a connection opened on each of the twin's contexts) beside
the bus messages. Exit 0 when every check holds.
  --profile FILE: both sides speak the profile's names (serve --profile with a copy whose declared
                  contexts are on free ports, qak-system --profile FILE); the wire lines checked are
                  the profile's (its load request, its accepting and refusing replies and spellings).
  --mosquitto   : Debian's mosquitto on a free loopback port, serve and qak-system both with --mqtt:
                  log.jsonl must have the sonardata published on the event topic and none over TCP.
                  Without mosquitto: exit 77, or 1 with env CI set.
"""
import json
import os
import re
import signal
import subprocess
import sys
import time
import urllib.request

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import loopback_broker  # noqa: E402

failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)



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
    sysport = loopback_broker.free_port()
    cmd = [cargotwin, "serve", scen, "--port", "0", "--speed", "1", "--no-camera", "--out", os.path.join(out, "session"),
           "--system", "qak:127.0.0.1:%d" % sysport, "--port-basicrobot", "0", "--port-productservice", "0", "--port-devices", "0"]
    qextra = []
    profile = os.path.abspath(a[a.index("--profile") + 1]) if "--profile" in a else None
    # the names on the wire: the default profile's unless --profile
    pdoc = json.load(open(profile or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scenarios", "profiles", "default.json")))
    if profile:
        twin_doc = dict(pdoc)
        twin_doc["contexts"] = ["127.0.0.1:%d" % loopback_broker.free_port() for _ in pdoc.get("contexts", [])]
        twin_profile = os.path.join(out, "twin-profile.json")
        json.dump(twin_doc, open(twin_profile, "w"), indent=1)
        cmd += ["--profile", twin_profile]
        qextra += ["--profile", profile]
    broker, mqtt_topic = None, pdoc.get("mqtt", {}).get("topic", "unibo/qak/events")
    if "--mosquitto" in a:
        broker = loopback_broker.start(out)
        if not broker:
            return loopback_broker.missing_rc()
        cmd += ["--mqtt", broker.address]
        qextra += ["--mqtt", broker.address]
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
                               ports["productservice"], "--devices", ports["devices"], "--layout", sc.get("layout", "tf25")] + qextra,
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
        # the profile's spelling of the load request and of its two answers
        load, actor = pdoc["load"], pdoc["cargoservice"]["actor"]
        req = "msg(%s,request,testactor,%s,%s" % (load["request"]["name"], actor, load["request"]["payload"].replace("PID", "10"))
        acc = load["accepted"]["payload"].replace("SLOT", pdoc.get("slots", {}).get("SLOT1", "SLOT1"))
        word = next((w for w, r in pdoc.get("refusal_reasons", {}).items() if r == "unknown_product"), "unknown_product")
        ref = load["refused"]["payload"].replace("REASON", word)
        check(any(x["event"] == "wire_out" and x["context"] == "system" and req in x["line"] for x in wire),
              "log.jsonl: the load request out to the system: " + req)
        check(any(x["event"] == "wire_in" and ("msg(%s,reply," % load["accepted"]["name"]) in x["line"] and acc in x["line"] for x in wire),
              "log.jsonl: the accepting reply in: %s %s" % (load["accepted"]["name"], acc))
        check(any(x["event"] == "wire_in" and ("msg(%s,reply," % load["refused"]["name"]) in x["line"] and ref in x["line"] for x in wire),
              "log.jsonl: the refusing reply in: %s %s" % (load["refused"]["name"], ref))
        if broker:
            pub = [x for x in wire if x["event"] == "wire_out" and x["context"] == "mqtt " + mqtt_topic and x["line"].startswith("msg(sonardata,")]
            tcp = [x for x in wire if x["event"] == "wire_out" and x["context"] == "system" and x["line"].startswith("msg(sonardata,")]
            check(len(pub) > 0 and not tcp, "log.jsonl: %d sonardata published on the broker's %s, %d over TCP to the system" % (len(pub), mqtt_topic, len(tcp)))
        check(any(x["event"] == "wire_in" and x["context"] == "basicrobot" and "moverobot" in x["line"] for x in wire),
              "log.jsonl: the system's moverobot on the basicrobot context")
        for c in ("basicrobot", "productservice", "devices"):
            check(any(x["event"] == "wire_opened" and x["context"] == c for x in wire), "log.jsonl: a connection opened on " + c)
        check(all("t" in x and "wall_us" in x and "conn" in x for x in wire), "log.jsonl: every wire entry has t, wall_us, conn")
    finally:
        if broker:
            broker.stop()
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
