#!/usr/bin/env python3
"""A minimal scripted external system for the tests of `cargotwin run --system qak:HOST:PORT`:
a QAK context (plain TCP, msg(...) lines, standard library only) that plays a team's cargoservice
and cargorobot against the twin's contexts.

usage: qak_peer.py CARGOTWIN SCENARIO OUTDIR CASE [--speed S]
  CASE load     : engage basicrobot; for every load_product from the twin's test actor ask the
                  productservice for the product (getProduct), refuse it when too heavy
                  (loadRefused: refused(overweight)), else answer loadedProduct: slot(SLOT1),
                  moverobot to the IOPort's pick-up cell, moverobot to SLOT1's pose (the twin's
                  environment takes and sets down the container), light the LED meanwhile, and go
                  HOME facing down.
  CASE hostile  : the same, while a second thread attacks every listener (item 5 of issue 15): a
                  line that does not parse, an unknown RECEIVER, a request from a non-owner, 1 MiB
                  without a newline, a client that never writes, one that vanishes mid-line, a
                  reconnect, 20 clients at once; and an alarm in the middle of a move.
It starts the twin on free ports (port 0, reading the printed port lines), checks every reply it
gets, then the run's report.json and events.jsonl. Exit 0 when every check holds.
"""
import json
import os
import re
import socket
import subprocess
import sys
import threading
import time

MSG = re.compile(r"^msg\((\w+),(\w+),(\w+),(\w+),(.*),(-?\d+)\)$")
failures = []
lock = threading.Lock()


def check(cond, what):
    with lock:
        print(("ok   " if cond else "FAIL ") + what, flush=True)
        if not cond:
            failures.append(what)


class Conn:
    """one TCP connection to a QAK context (or from the twin, accepted)"""

    def __init__(self, sock, name):
        self.sock = sock
        self.name = name
        self.buf = b""
        self.seq = 0

    @staticmethod
    def to(port, name):
        return Conn(socket.create_connection(("127.0.0.1", port), timeout=10), name)

    def send(self, msgid, msgtype, receiver, payload, sender=None):
        self.seq += 1
        line = "msg(%s,%s,%s,%s,%s,%d)\n" % (msgid, msgtype, sender or self.name, receiver, payload, self.seq)
        self.sock.sendall(line.encode("ascii"))

    def raw(self, data):
        self.sock.sendall(data)

    def line(self, timeout):
        end = time.time() + timeout
        while b"\n" not in self.buf:
            left = end - time.time()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                return None
            except OSError:
                return None
            if not chunk:
                return None
            self.buf += chunk
        text, self.buf = self.buf.split(b"\n", 1)
        return text.decode("ascii", "replace").rstrip("\r")

    def reply(self, name, timeout=60):
        """the next reply called `name` (other lines are skipped), as (answerer, payload)"""
        end = time.time() + timeout
        while time.time() < end:
            ln = self.line(end - time.time())
            if ln is None:
                return None
            m = MSG.match(ln)
            if m and m.group(2) == "reply" and m.group(1) == name:
                return m.group(3), m.group(5)
        return None


def start_twin(cargotwin, scenario, outdir, sysport, speed):
    cmd = [cargotwin, "run", scenario, "--out", outdir, "-q", "--system", "qak:127.0.0.1:%d" % sysport,
           "--port-basicrobot", "0", "--port-productservice", "0", "--port-devices", "0", "--speed", str(speed),
           "--wall-limit", "300"]
    twin = subprocess.Popen(cmd, stdout=subprocess.PIPE, text=True)
    ports = {}
    while len(ports) < 3:
        ln = twin.stdout.readline()
        if not ln:
            raise SystemExit("the twin ended before printing its ports")
        m = re.match(r"cargotwin: qak: listening (\w+) [\d.]+:(\d+)", ln)
        if m:
            ports[m.group(1)] = int(m.group(2))
    return twin, ports


class Robot:
    """the team's cargorobot: basicrobot24 over its context"""

    def __init__(self, port):
        self.c = Conn.to(port, "cargorobot")
        self.c.send("engage", "request", "basicrobot", "engage(cargorobot,330)")
        r = self.c.reply("engagedone", 10)
        check(r == ("engager", "engagedone(cargorobot)"), "engage -> engagedone(cargorobot) from engager: %r" % (r,))

    def move(self, x, y):
        self.c.send("moverobot", "request", "basicrobot", "moverobot(%d,%d)" % (x, y))
        end = time.time() + 120
        while time.time() < end:
            ln = self.c.line(end - time.time())
            if ln is None:
                break
            m = MSG.match(ln)
            if m and m.group(1) in ("moverobotdone", "moverobotfailed"):
                if m.group(1) == "moverobotdone":
                    # basicrobot24 follows moverobotdone with a robotstate reply
                    st = self.c.reply("robotstate", 10)
                    check(st is not None, "moverobotdone is followed by robotstate: %r" % (st,))
                return m.group(1), m.group(5)
        return None

    def state(self):
        self.c.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
        return self.c.reply("robotstate", 60)


def hostile(ports, done):
    """item 5: every kind of hostile peer, on every listener; the twin must go on"""
    br, ps, dv = ports["basicrobot"], ports["productservice"], ports["devices"]
    silent = Conn.to(br, "silent")  # connects and never writes (kept open to the end)
    a = Conn.to(br, "alien")
    a.raw(b"this is not a msg line\n")
    a.raw(b"msg(Engage,request,alien,basicrobot,engage(alien,330),1)\n")
    a.send("moverobot", "request", "robot", "moverobot(1,1)")  # unknown RECEIVER
    a.send("moverobot", "request", "basicrobot", "moverobot(1,1)")  # not the owner
    r = a.reply("moverobotfailed", 120)
    check(r is not None and r[1] == "moverobotfailed(none,youarenotowner)", "non-owner moverobot -> moverobotfailed(none,youarenotowner): %r" % (r,))
    p = Conn.to(ps, "gui")
    p.raw(b"msg(getProduct,request,gui,productservice,product(17)\n")  # does not parse
    p.send("getProduct", "request", "productservice", "product(17)")
    r = p.reply("getProductAnswer", 20)
    check(r is not None and '"productId":17' in r[1] and r[1].startswith("product('"), "getProduct(17) -> product('{...17...}'): %r" % (r,))
    p.send("getProduct", "dispatch", "productservice", "product(17)")  # not a request
    d = Conn.to(dv, "gui")
    d.send("led", "dispatch", "led", "led(purple)")
    d.send("led", "dispatch", "lamp", "led(on)")
    big = Conn.to(dv, "flood")
    try:
        big.raw(b"x" * (1 << 20) + b"yy")  # 1 MiB + 2 without a newline: dropped
    except OSError:
        pass
    gone = Conn.to(br, "gone")
    gone.raw(b"msg(getrobotstate,request,gone,basicrobot,getrob")  # vanishes mid-line
    gone.sock.close()
    again = Conn.to(br, "gone")  # reconnects
    again.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
    r = again.reply("robotstate", 120)
    check(r is not None and r[1].startswith("robotstate(pos("), "after a reconnect: getrobotstate -> %r" % (r,))
    crowd = [Conn.to(br, "c%d" % i) for i in range(20)]
    for c in crowd:
        c.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
    got = [c.reply("robotstate", 120) for c in crowd]
    check(all(g is not None and g[0] == "robotpos" for g in got), "20 clients at once: each one its robotstate (%d of 20)" % sum(g is not None for g in got))
    done.wait(300)
    silent.sock.close()


def main():
    cargotwin, scenario, outdir, case = sys.argv[1:5]
    speed = float(sys.argv[sys.argv.index("--speed") + 1]) if "--speed" in sys.argv else 1.0
    ctx = socket.socket()
    ctx.bind(("127.0.0.1", 0))
    ctx.listen(4)
    twin, ports = start_twin(cargotwin, scenario, outdir, ctx.getsockname()[1], speed)
    ctx.settimeout(30)
    tester, _ = ctx.accept()
    t = Conn(tester, "cargoservice")
    robot = Robot(ports["basicrobot"])
    products = Conn.to(ports["productservice"], "cargoservice")
    devices = Conn.to(ports["devices"], "cargoservice")
    done = threading.Event()
    attacker = None
    if case == "hostile":
        attacker = threading.Thread(target=hostile, args=(ports, done))
        attacker.start()
    served = 0
    sonar = 0
    end = time.time() + 200
    while time.time() < end:
        ln = t.line(end - time.time())
        if ln is None:
            break
        m = MSG.match(ln)
        if not m:
            check(False, "the test actor's line parses: " + ln[:80])
            continue
        if m.group(1) == "sonardata":
            sonar += 1
            continue
        if m.group(1) != "load_product":
            continue
        check(m.group(2) == "request" and m.group(3) == "testactor" and m.group(4) == "cargoservice", "load_product from testactor: " + ln)
        pid = int(re.match(r"product\((\d+)\)", m.group(5)).group(1))
        products.send("getProduct", "request", "productservice", "product(%d)" % pid)
        r = products.reply("getProductAnswer", 20)
        check(r is not None, "getProduct(%d) answered" % pid)
        weight = json.loads(re.match(r"product\('(.*)'\)$", r[1]).group(1))["weight"] if r else 0
        if weight > 500:
            t.send("loadRefused", "reply", "testactor", "refused(overweight)")
            continue
        t.send("loadedProduct", "reply", "testactor", "slot(SLOT1)")
        devices.send("led", "dispatch", "led", "led(on)")
        r = robot.move(0, 4)
        check(r == ("moverobotdone", "moverobotdone(ok)"), "moverobot to the IOPort's pick-up cell: %r" % (r,))
        if case == "hostile":
            # an alarm in the middle of a move: it stops after the current cell and fails
            robot.c.send("moverobot", "request", "basicrobot", "moverobot(0,1)")
            time.sleep(0.3 / speed)
            robot.c.send("alarm", "event", "none", "alarm(frompython)")
            r = robot.c.reply("moverobotfailed", 60)
            check(r is not None, "an alarm mid-move -> moverobotfailed: %r" % (r,))
        r = robot.move(1, 1)
        check(r == ("moverobotdone", "moverobotdone(ok)"), "moverobot to SLOT1's pose: %r" % (r,))
        # it came up from the IOPort: turn to face the bay; the environment sets the container down,
        # and the next request (getrobotstate) waits for the stroke
        robot.c.send("setdirection", "dispatch", "basicrobot", "dir(right)")
        r = robot.state()
        check(r == ("robotpos", "robotstate(pos(1,1),RIGHT)"), "at SLOT1's pose facing its bay: %r" % (r,))
        devices.send("led", "dispatch", "led", "led(off)")
        r = robot.move(0, 0)
        check(r is not None and r[0] == "moverobotdone", "moverobot HOME: %r" % (r,))
        robot.c.send("setdirection", "dispatch", "basicrobot", "dir(down)")
        r = robot.state()
        check(r == ("robotpos", "robotstate(pos(0,0),DOWN)"), "at HOME facing down: %r" % (r,))
        served += 1
    done.set()
    if attacker:
        attacker.join(60)
    twin.wait(120)
    check(twin.returncode == 0, "the twin's verdict: exit %s" % twin.returncode)
    check(served == 1, "one load served (%d)" % served)
    check(sonar > 0, "sonardata events reached the system's context (%d)" % sonar)
    report = json.load(open(os.path.join(outdir, "report.json")))
    check(report["final"]["slots"].get("SLOT1") == 17, "SLOT1 holds container 17: %r" % report["final"]["slots"])
    print("pacing: %r" % report.get("pacing"))
    events = [json.loads(x) for x in open(os.path.join(outdir, "events.jsonl"))]
    wire = [e for e in events if "event" in e]
    check(any(e["event"] == "wire_out" and "load_product" in e.get("line", "") for e in wire), "events.jsonl: the load_product line out")
    check(all("wall_us" in e and "conn" in e and "t" in e for e in wire), "events.jsonl: every wire entry has t, wall_us, conn")
    if case == "hostile":
        errs = [e["reason"] for e in wire if e["event"] == "wire_error"]
        for needle in ["unexpected", "variable Engage", "no actor robot", "not_owner", "is not a request of the productservice",
                       "led(purple)", "no actor lamp", "1048576 bytes"]:
            check(any(needle in r for r in errs) or any(needle in e.get("reason", "") for e in wire if e["event"] == "wire_dropped"),
                  "wire_error logged: " + needle)
        check(any(e["event"] == "wire_closed" and "lost" in e.get("reason", "") for e in wire), "a peer vanishing mid-line is logged")
    ctx.close()
    if failures:
        print("%d check(s) failed" % len(failures), file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main())
