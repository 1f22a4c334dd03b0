#!/usr/bin/env python3
"""`"handling": "commanded"` over the QAK wire: a scripted external system that works the clamp
itself, with the gripper requests of docs/QAK-WIRE.md §7 ("Container handling") to actor `gripper`
on the basicrobot context, and checks every reply string.

usage: commanded_peer.py CARGOTWIN SCENARIO OUTDIR [--speed S]
The scenario (tests/qakenv/one-load-commanded.json) asks for PID 17; the peer accepts it into SLOT1,
moves to the IOPort's pick-up cell, sends take_container: take(ioport) (containertaken: ok(ioport)),
moves to SLOT1's pose, turns to face the bay, sends release_container: release(SLOT1)
(containerreleased: ok(SLOT1)) and goes HOME. Before the container is there it asks for a take at
HOME (takefailed: the clamp reaches nothing); after it, a release with nothing aboard (releasefailed).
The twin's timeline sends a second request 1 s after the container is stored (a container_stored
trigger: a physical event, which a system over the wire does not have to report), refused here.
Then it checks the run's report.json (verdict, final state, the environment took no container by
itself) and events.jsonl (the gripper's lines on the wire). Exit 0 when every check holds.
"""
import json
import os
import re
import socket
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
from qak_peer import MSG, Conn, Robot, check, failures, start_twin  # noqa: E402


def grip(robot, msgid, payload, want):
    """a gripper request on the basicrobot context, and its reply (name, payload)"""
    robot.c.send(msgid, "request", "gripper", payload)
    end = time.time() + 60
    while time.time() < end:
        ln = robot.c.line(end - time.time())
        if ln is None:
            break
        m = MSG.match(ln)
        if m and m.group(2) == "reply" and m.group(1) in want:
            return m.group(3), m.group(1), m.group(5)
    return None


def main():
    cargotwin, scenario, outdir = sys.argv[1:4]
    speed = float(sys.argv[sys.argv.index("--speed") + 1]) if "--speed" in sys.argv else 1.0
    ctx = socket.socket()
    ctx.bind(("127.0.0.1", 0))
    ctx.listen(4)
    twin, ports = start_twin(cargotwin, scenario, outdir, ctx.getsockname()[1], speed)
    ctx.settimeout(30)
    tester, _ = ctx.accept()
    t = Conn(tester, "cargoservice")
    robot = Robot(ports["basicrobot"])
    served = refused = 0
    end = time.time() + 200
    while time.time() < end and refused == 0:
        ln = t.line(end - time.time())
        if ln is None:
            break
        m = MSG.match(ln)
        if not m or m.group(1) != "load_product":
            continue
        pid = int(re.match(r"product\((\d+)\)", m.group(5)).group(1))
        if served:
            # the second request, sent by the twin on the container_stored trigger
            t.send("loadRefused", "reply", "testactor", "refused(overweight)")
            refused += 1
            continue
        check(pid == 17, "the first request is for PID 17: %d" % pid)
        t.send("loadedProduct", "reply", "testactor", "slot(SLOT1)")
        # nothing in reach at HOME: the clamp closes on air
        r = grip(robot, "take_container", "take(ioport)", ("containertaken", "takefailed"))
        check(r is not None and r[:2] == ("gripper", "takefailed") and r[2].startswith("fail("), "a take at HOME -> takefailed: %r" % (r,))
        r = robot.move(0, 4)
        check(r == ("moverobotdone", "moverobotdone(ok)"), "moverobot to the IOPort's pick-up cell: %r" % (r,))
        r = robot.state()
        check(r == ("robotpos", "robotstate(pos(0,4),DOWN)"), "at the pick-up cell facing the port: %r" % (r,))
        # the container is delivered at t = 2 s; wait for it (the sonar is the team's business)
        time.sleep(max(0.0, 3.0 / speed))
        r = grip(robot, "take_container", "take(ioport)", ("containertaken", "takefailed"))
        check(r == ("gripper", "containertaken", "ok(ioport)"), "take_container: take(ioport) -> containertaken: ok(ioport): %r" % (r,))
        r = robot.move(1, 1)
        check(r == ("moverobotdone", "moverobotdone(ok)"), "moverobot to SLOT1's pose: %r" % (r,))
        robot.c.send("setdirection", "dispatch", "basicrobot", "dir(right)")
        r = robot.state()
        check(r == ("robotpos", "robotstate(pos(1,1),RIGHT)"), "at SLOT1's pose facing its bay: %r" % (r,))
        r = grip(robot, "release_container", "release(SLOT1)", ("containerreleased", "releasefailed"))
        check(r == ("gripper", "containerreleased", "ok(SLOT1)"), "release_container: release(SLOT1) -> containerreleased: ok(SLOT1): %r" % (r,))
        r = grip(robot, "release_container", "release(SLOT1)", ("containerreleased", "releasefailed"))
        check(r is not None and r[:2] == ("gripper", "releasefailed"), "a release with nothing aboard -> releasefailed: %r" % (r,))
        r = robot.move(0, 0)
        check(r is not None and r[0] == "moverobotdone", "moverobot HOME: %r" % (r,))
        robot.c.send("setdirection", "dispatch", "basicrobot", "dir(down)")
        r = robot.state()
        check(r == ("robotpos", "robotstate(pos(0,0),DOWN)"), "at HOME facing down: %r" % (r,))
        served += 1
    twin.wait(120)
    check(twin.returncode == 0, "the twin's verdict: exit %s" % twin.returncode)
    check(served == 1 and refused == 1, "one load served, the stored-triggered one refused (%d, %d)" % (served, refused))
    report = json.load(open(os.path.join(outdir, "report.json")))
    check(report["final"]["slots"].get("SLOT1") == 17, "SLOT1 holds container 17: %r" % report["final"]["slots"])
    check(report.get("qak", {}).get("handling") == "commanded", "the report says handling commanded: %r" % report.get("qak"))
    for e in report.get("expectations", []):
        check(e.get("passed"), "expectation: %s -- %s" % (e.get("text"), e.get("detail")))
    events = [json.loads(x) for x in open(os.path.join(outdir, "events.jsonl"))]
    wire = [e for e in events if "event" in e]
    bus = [e for e in events if "event" not in e]
    check(not any(e.get("id") in ("auto_take", "auto_release") for e in bus), "the environment worked the clamp by itself nowhere")
    for needle in ("msg(take_container,request,cargorobot,gripper,take(ioport)", "msg(containertaken,reply,gripper,cargorobot,ok(ioport)",
                   "msg(release_container,request,cargorobot,gripper,release(SLOT1)", "msg(containerreleased,reply,gripper,cargorobot,ok(SLOT1)"):
        check(any(needle in e.get("line", "") for e in wire), "events.jsonl: " + needle)
    ctx.close()
    if failures:
        print("%d check(s) failed" % len(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
