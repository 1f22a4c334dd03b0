#!/usr/bin/env python3
"""A scenario with the reference external system as the system under test, over the wire:
`cargotwin run SCENARIO --system qak:127.0.0.1:P` (the twin's contexts on free ports) and
`cargotwin qak-system --port P ...` pointed at them, configured from the scenario (layout,
max_load_kg, dfree_cm, product_timeout_s). Needs the twin's side of the wire (run --system qak:).

usage: over_wire.py CARGOTWIN SCENARIO OUTDIR [--profile FILE] [--mqtt HOST:PORT] [--timeout S] [--check-pacing]
prints the run's verdict and each expectation; exit status: the run's (0 passed, 1 failed, ...).
--check-pacing: also print the largest lag behind the wall clock, and fail (exit 1) unless the
report has its pacing figures and a pacing warning exactly when that lag is over 50 ms.
The qak-system's log is OUTDIR/qak-system.log.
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


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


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
    port = free_port()
    twin = subprocess.Popen([cargotwin, "run", scen, "--system", "qak:127.0.0.1:%d" % port, "--port-basicrobot", "0",
                             "--port-productservice", "0", "--port-devices", "0", "--out", os.path.join(out, "run"), "--quiet"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    ports = {}
    rx = re.compile(r"^cargotwin: qak: listening (\w+) ([\w.]+):(\d+)")
    while len(ports) < 3:
        line = twin.stdout.readline()
        if not line:
            print("the twin ended before listening:", twin.stderr.read())
            return 3
        m = rx.match(line)
        if m:
            ports[m.group(1)] = "%s:%s" % (m.group(2), m.group(3))
    threading.Thread(target=lambda: [None for _ in twin.stdout], daemon=True).start()
    cmd = [cargotwin, "qak-system", "--port", str(port), "--basicrobot", ports["basicrobot"], "--productservice", ports["productservice"],
           "--devices", ports["devices"], "--layout", layout]
    for k, flag in (("max_load_kg", "--max-load-kg"), ("dfree_cm", "--dfree-cm"), ("product_timeout_s", "--product-timeout-s")):
        if k in cfg:
            cmd += [flag, str(cfg[k])]
    if opt("--profile"):
        cmd += ["--profile", opt("--profile")]
    if opt("--mqtt"):
        cmd += ["--mqtt", opt("--mqtt")]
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
    for w in r.get("warnings", []):
        print("  warning:", w)
    if "--check-pacing" in a:
        p = r.get("pacing", {})
        if "max_lag_ms" not in p:
            print("FAIL the report has no pacing.max_lag_ms")
            return 1
        lag = p["max_lag_ms"]
        warned = any(w.startswith("pacing:") for w in r.get("warnings", []))
        print("largest lag behind the wall clock: %s ms at t=%s s (speed %s); pacing warning %s" % (lag, p.get("max_lag_at_s"), p.get("speed"),
                                                                                               "present" if warned else "absent"))
        # the report rounds the lag to 0.1 ms; the warning is decided on the unrounded figure
        if abs(lag - 50) > 0.1 and warned != (lag > 50):
            print("FAIL the report's pacing warning must be there exactly when the lag is over 50 ms")
            return 1
    return rc


if __name__ == "__main__":
    sys.exit(main())
