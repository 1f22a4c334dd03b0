#!/usr/bin/env python3
"""`cargotwin serve` shows the same with the built-in cargo logic in process and loaded as a
cargo-level library (`--system libcargo.so`), judged through serve's HTTP API and its log file only.

usage: library_same.py CARGOTWIN LIBCARGO SCENARIO OUTDIR [--timeout S]
Both sessions run the scenario at 20x side by side. Each is polled until every request of the
scenario has ended and the robot rests at HOME; then the two are compared:
  - the message log (log.jsonl) line for line, up to the earlier of the two moments (the sessions
    are sampled at different wall instants, so the tails differ in length, not in content);
  - the state: the requests (pid, outcome, slot), the slots, the containers (pid, where, slot), the
    load and the LED.
Exit 0 when both match.
"""
import json
import os
import re
import subprocess
import sys
import time
import urllib.request

failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)


def get(url):
    with urllib.request.urlopen(url, timeout=30) as r:
        return r.read().decode("utf-8", "replace")


def start(cmd, cwd):
    p = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True, cwd=cwd)
    while True:
        line = p.stdout.readline()
        if not line:
            raise RuntimeError("serve ended before printing its address (exit %s): %s" % (p.wait(), " ".join(cmd)))
        m = re.search(r"http://127\.0\.0\.1:(\d+)/", line)
        if m:
            return p, "http://127.0.0.1:%s" % m.group(1)


def settled(st, nreq):
    ended = len(st["requests"]) == nreq and all(r["outcome"] != "pending" for r in st["requests"])
    home = st["robot"]["cell"] == [0, 0] and st["robot"]["speed_mps"] < 0.01 and st["robot"]["task"] in ("idle", "")
    return ended and home


def summary(st):
    return {
        "requests": sorted((r["pid"], r["outcome"], r.get("slot", "")) for r in st["requests"]),
        "slots": st["slots"],
        "containers": sorted((c["pid"], c["where"], c["slot"]) for c in st["containers"]),
        "load_kg": st["load_kg"],
        "led": st["led"],
    }


def main():
    a = sys.argv[1:]
    if len(a) < 4:
        print(__doc__)
        return 2
    cargotwin, lib, scen, out = (os.path.abspath(x) for x in a[:4])
    timeout = float(a[a.index("--timeout") + 1]) if "--timeout" in a else 120
    sc = json.load(open(scen))
    nreq = sum(1 for x in sc["timeline"] if x["do"] == "request_load")
    os.makedirs(out, exist_ok=True)
    kinds = {"in-process": [], "library": ["--system", lib]}
    procs, bases, states = {}, {}, {}
    try:
        for k, extra in kinds.items():
            d = os.path.join(out, k)
            os.makedirs(d, exist_ok=True)
            procs[k], bases[k] = start([cargotwin, "serve", scen, "--port", "0", "--speed", "20", "--no-camera", "--out", d] + extra, d)
        w0 = time.time()
        while time.time() - w0 < timeout and len(states) < len(kinds):
            for k in kinds:
                if k not in states:
                    st = json.loads(get(bases[k] + "/api/state"))
                    if settled(st, nreq):
                        states[k] = st
            time.sleep(0.3)
        check(len(states) == len(kinds), "both sessions ended every request with the robot at rest at HOME within %.0f s wall" % timeout)
        if len(states) < len(kinds):
            return 1
        t_cut = min(st["t"] for st in states.values())
        logs = {k: [json.loads(line) for line in get(bases[k] + "/api/log.jsonl").splitlines() if line.strip()] for k in kinds}
        cut = {k: [e for e in v if e.get("t", 0) <= t_cut] for k, v in logs.items()}
        a_, b_ = cut["in-process"], cut["library"]
        first = next((i for i, (x, y) in enumerate(zip(a_, b_)) if x != y), None)
        check(len(a_) > 50, "the log up to t=%.3f s holds the session's messages (%d entries)" % (t_cut, len(a_)))
        check(first is None and len(a_) == len(b_),
              "log.jsonl identical up to t=%.3f s: %d vs %d entries%s" % (t_cut, len(a_), len(b_),
                                                                         "" if first is None else "; first difference at entry %d: %s vs %s" % (first, a_[first], b_[first])))
        sa, sb = summary(states["in-process"]), summary(states["library"])
        for key in sa:
            check(sa[key] == sb[key], "state %s equal: %s%s" % (key, json.dumps(sa[key])[:200], "" if sa[key] == sb[key] else " vs " + json.dumps(sb[key])[:200]))
    finally:
        for p in procs.values():
            p.terminate()
        for p in procs.values():
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
    return 1 if failures else 0


if __name__ == "__main__":
    sys.exit(main())
