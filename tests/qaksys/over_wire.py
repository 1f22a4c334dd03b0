#!/usr/bin/env python3
"""A scenario with the reference external system as the system under test, over the wire:
`cargotwin run SCENARIO --system qak:127.0.0.1:P` (the twin's contexts on free ports) and
`cargotwin qak-system --port P ...` pointed at them, configured from the scenario (layout,
max_load_kg, dfree_cm, product_timeout_s). Needs the twin's side of the wire (run --system qak:).

usage: over_wire.py CARGOTWIN SCENARIO OUTDIR [--profile FILE] [--sonar-by-twin] [--mqtt HOST:PORT | --mosquitto] [--timeout S] [--check-pacing]
  --profile FILE: both sides speak the profile's names: qak-system gets FILE, the twin a copy of it
                  whose declared "contexts" are on free ports (tests run in parallel); each such
                  context is then probed with one line, which must be in the twin's events.jsonl
                  as a wire_in entry of that context (the twin stands in for it).
  --sonar-by-twin: the profile (FILE, or scenarios/profiles/default.json) with "sonar_watcher":
                  {"by": "twin"} on both sides: qak-system runs no sonar watcher, the twin stands in for
                  it. Checked: the twin sent the watcher's events in the profile's names (wire_out of
                  the profile's sonar_error name from the watcher's actor), the report says
                  sonar_watcher twin, and qak-system says it runs no watcher of its own.
  --mosquitto   : start Debian's mosquitto on a free loopback port (a generated configuration in
                  OUTDIR) and give both sides --mqtt: the events travel over the broker. Checked:
                  the twin published its sonardata there (wire_out entries of context "mqtt TOPIC")
                  and sent none to the system over TCP. Without mosquitto: exit 77, or 1 with env CI.
  --check-pacing: also print the largest lag behind the wall clock, and fail unless the report has
                  its pacing figures and a pacing warning exactly when that lag is over 50 ms.
prints the run's verdict and each expectation; exit status: the run's (0 passed, 1 failed, ...),
1 when a check above fails. The qak-system's log is OUTDIR/qak-system.log.
"""
import json
import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import loopback_broker  # noqa: E402



def main():
    a = sys.argv[1:]
    if len(a) < 3:
        print(__doc__)
        return 2
    cargotwin, scen, out = a[0], a[1], a[2]
    opt = lambda k: a[a.index(k) + 1] if k in a else None
    timeout = float(opt("--timeout") or 900)
    os.makedirs(out, exist_ok=True)
    sc = json.load(open(scen))
    cfg = sc.get("config", {})
    layout = sc.get("layout", "tf25")
    if isinstance(layout, dict):
        path = os.path.join(out, "layout.json")
        json.dump(layout, open(path, "w"))
        layout = path
    elif layout.endswith(".json"):
        layout = os.path.join(os.path.dirname(os.path.abspath(scen)), layout)
    port = loopback_broker.free_port()
    profile = opt("--profile")
    by_twin = "--sonar-by-twin" in a
    if by_twin:
        base = profile or os.path.join(os.path.dirname(os.path.abspath(__file__)), "..", "..", "scenarios", "profiles", "default.json")
        doc = json.load(open(base))
        doc["sonar_watcher"] = {"by": "twin", "actor": doc.get("sonar_watcher", {}).get("actor", "sonarwatcher")}
        profile = os.path.join(out, "system-profile.json")
        json.dump(doc, open(profile, "w"), indent=1)
    twin_args = []
    if profile:
        # the twin's copy: the declared contexts on free ports (a fixed one would collide between tests)
        doc = json.load(open(profile))
        doc["contexts"] = ["127.0.0.1:%d" % loopback_broker.free_port() for _ in doc.get("contexts", [])]
        twin_profile = os.path.join(out, "twin-profile.json")
        json.dump(doc, open(twin_profile, "w"), indent=1)
        twin_args += ["--profile", twin_profile]
    broker = None
    mqtt = opt("--mqtt")
    if "--mosquitto" in a:
        broker = loopback_broker.start(out)
        if not broker:
            return loopback_broker.missing_rc()
        mqtt = broker.address
    if mqtt:
        twin_args += ["--mqtt", mqtt]
    twin = subprocess.Popen([cargotwin, "run", scen, "--system", "qak:127.0.0.1:%d" % port, "--port-basicrobot", "0",
                             "--port-productservice", "0", "--port-devices", "0", "--out", os.path.join(out, "run"), "--quiet"] + twin_args,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ports, standins = {}, []
    rx = re.compile(r"^cargotwin: qak: listening (context \S+|\w+) ([\w.]+):(\d+)")
    while True:
        line = twin.stdout.readline()
        if not line:
            print("the twin ended before listening:", twin.stderr.read())
            return 3
        m = rx.match(line)
        if m and m.group(1).startswith("context "):
            standins.append((m.group(1), int(m.group(3))))
        elif m:
            ports[m.group(1)] = "%s:%s" % (m.group(2), m.group(3))
        if line.startswith("cargotwin: qak: the test actor connects"):
            break
    threading.Thread(target=lambda: [None for _ in twin.stdout], daemon=True).start()
    failures = []
    if profile and len(standins) != len(doc.get("contexts", [])):
        failures.append("the twin listens on %d stand-in contexts, the profile declares %d" % (len(standins), len(doc["contexts"])))
    # a QAK context connects to every declared context before it starts its actors: one probe line each
    probes = {}
    for name, p in standins:
        probes[name] = "msg(probe,dispatch,prober,gui,probe(%d),1)" % p
        with socket.create_connection(("127.0.0.1", p), timeout=5) as c:
            c.sendall((probes[name] + "\n").encode())
            time.sleep(0.1)
    cmd = [cargotwin, "qak-system", "--port", str(port), "--basicrobot", ports["basicrobot"], "--productservice", ports["productservice"],
           "--devices", ports["devices"], "--layout", layout]
    for k, flag in (("max_load_kg", "--max-load-kg"), ("dfree_cm", "--dfree-cm"), ("product_timeout_s", "--product-timeout-s")):
        if k in cfg:
            cmd += [flag, str(cfg[k])]
    if profile:
        cmd += ["--profile", profile]
    if mqtt:
        cmd += ["--mqtt", mqtt]
    log = open(os.path.join(out, "qak-system.log"), "w")
    qs = subprocess.Popen(cmd, stdout=subprocess.DEVNULL, stderr=log)
    t0 = time.time()
    try:
        rc = twin.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        twin.send_signal(signal.SIGTERM)
        rc = twin.wait(timeout=30)
    wall = time.time() - t0
    qs.send_signal(signal.SIGTERM)
    qrc = qs.wait(timeout=10)
    if broker:
        broker.stop()
    err = twin.stderr.read()
    try:
        r = json.load(open(os.path.join(out, "run", "report.json")))
    except (OSError, ValueError):
        print("no report; the twin said:", err[-2000:])
        return 3
    print("%s: %s (exit %d, end %s, %.0f s wall; qak-system exit %d)" % (sc.get("name"), "PASSED" if r.get("passed") else "FAILED", rc,
                                                                        r.get("end_reason"), wall, qrc))
    for e in r.get("expectations", []):
        print("  %s %s -- %s" % ("ok  " if e.get("passed") else "FAIL", e.get("text"), e.get("detail")))
    for v in r.get("invariant_violations", [])[:5]:
        print("  violation:", v)
    if "pacing" in r:
        print("  pacing:", json.dumps(r["pacing"]))
    if "qak" in r:
        print("  qak:", json.dumps(r["qak"]))
    # the wire's side of the checks, from events.jsonl
    entries = []
    for line in open(os.path.join(out, "run", "events.jsonl")):
        e = json.loads(line)
        if e.get("event", "").startswith("wire_"):
            entries.append(e)
    for name, line in probes.items():
        if not any(e["event"] == "wire_in" and e.get("context") == name and e.get("line") == line for e in entries):
            failures.append("the probe line sent to the stand-in %s is not in events.jsonl as a wire_in of that context" % name)
    if mqtt:
        topic = r.get("qak", {}).get("mqtt", {}).get("topic", "?")
        pub = [e for e in entries if e["event"] == "wire_out" and e.get("context") == "mqtt " + topic and e.get("line", "").startswith("msg(sonardata,")]
        tcp = [e for e in entries if e["event"] == "wire_out" and e.get("context") == "system" and e.get("line", "").startswith("msg(sonardata,")]
        print("  mqtt: %d sonardata published on %s, %d sent to the system over TCP" % (len(pub), topic, len(tcp)))
        if not pub:
            failures.append("no sonardata published on the broker (wire_out of context mqtt %s)" % topic)
        if tcp:
            failures.append("%d sonardata went to the system over TCP although its events travel over MQTT" % len(tcp))
    if profile:
        name = json.load(open(profile)).get("load", {}).get("request", {}).get("name")
        sent = [e for e in entries if e["event"] == "wire_out" and e.get("context") == "system" and e.get("line", "").startswith("msg(%s,request," % name)]
        print("  %d load requests sent as %s" % (len(sent), name))
        if name and not sent:
            failures.append("no load request went out in the profile's name %s" % name)
    if by_twin:
        pdoc = json.load(open(profile))
        ev = pdoc.get("sonar_events", {}).get("sonar_error", {}).get("name", "sonar_error")
        actor = pdoc["sonar_watcher"]["actor"]
        ctx = ("mqtt " + r.get("qak", {}).get("mqtt", {}).get("topic", "?")) if mqtt else "system"
        sent = [e for e in entries if e["event"] == "wire_out" and e.get("context") == ctx and e.get("line", "").startswith("msg(%s,event,%s," % (ev, actor))]
        print("  the twin as the sonar watcher: %d %s events sent (%s)%s" % (len(sent), ev, ctx, (": " + sent[0]["line"]) if sent else ""))
        if not sent:
            failures.append("the twin sent no %s event from %s to %s" % (ev, actor, ctx))
        if r.get("qak", {}).get("sonar_watcher") != "twin":
            failures.append("the report's qak.sonar_watcher is %r, not twin" % r.get("qak", {}).get("sonar_watcher"))
        log.close()
        if "no sonar watcher of its own" not in open(os.path.join(out, "qak-system.log")).read():
            failures.append("qak-system does not say it runs without a sonar watcher of its own")
    for w in r.get("warnings", []):
        print("  warning:", w)
    if "--check-pacing" in a:
        p = r.get("pacing", {})
        if "max_lag_ms" not in p:
            failures.append("the report has no pacing.max_lag_ms")
        else:
            lag = p["max_lag_ms"]
            warned = any(w.startswith("pacing:") for w in r.get("warnings", []))
            print("largest lag behind the wall clock: %s ms at t=%s s (speed %s); pacing warning %s" % (lag, p.get("max_lag_at_s"), p.get("speed"),
                                                                                                   "present" if warned else "absent"))
            # the report rounds the lag to 0.1 ms; the warning is decided on the unrounded figure
            if abs(lag - 50) > 0.1 and warned != (lag > 50):
                failures.append("the report's pacing warning must be there exactly when the lag is over 50 ms")
    for f in failures:
        print("  FAIL", f)
    return rc if not failures else max(rc, 1)


if __name__ == "__main__":
    sys.exit(main())
