#!/usr/bin/env python3
"""The reference external system (cargotwin qak-system) driven over the wire only, before the twin's
own side exists: basicrobot24 is wire_basicrobot_demo (basicrobot24's logic over a timed fake
motion, on tf25's map), the productservice and the devices context are small fakes here (standard
library sockets), and this script is the test actor and the sonar device.

usage: qaksys_e2e.py CARGOTWIN DEMO [--profile FILE] [--mqtt-peer MQTT_PEER]
  --profile: run the system renamed through that profile (the test expects scenarios/profiles/renamed.json's names)
  --mqtt-peer: start a real mosquitto on a free loopback port; the system gets --mqtt and the
               sonar readings travel over the broker (through tests/qaksys/mqtt_peer, a client of
               the twin's own MQTT wrapper); its events (alarm, ...) are read from the broker.

What it checks (every reply string exactly):
  1. a load of product 17 (170 kg) is accepted into SLOT1; after the sonar sees a container for 3 s
     the system drives basicrobot24 (engage, moverobot to the IOPort, setdirection + getrobotstate,
     moverobot to SLOT1's pose, ...) and the job ends (movedProduct in its log);
  2. product 99 (600 kg) is refused overweight, product 5 (unknown) unknown_product;
  3. a load of 23 into SLOT2, and a sonar fault (out of range) while the robot moves: the alarm
     reaches basicrobot24, the LED is switched on at the devices context, then off after the fault,
     and the job still ends in SLOT2;
  4. a bad line and a message to an unknown actor change nothing (the system goes on);
  5. basicrobot24 restarted on the same port: the system reconnects and engages again;
  6. SIGTERM: it exits 0 within 5 s.
Exit 0 when every check holds; 1 with the failed checks listed.
"""
import json
import os
import re
import shutil
import signal
import socket
import subprocess
import sys
import tempfile
import threading
import time

sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import loopback_broker  # noqa: E402
from loopback_broker import free_port  # noqa: E402

failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what, flush=True)
    if not cond:
        failures.append(what)


class Reader:
    """collects a process's output lines on a thread"""

    def __init__(self, stream, tag):
        self.lines = []
        self.lock = threading.Lock()
        self.tag = tag
        threading.Thread(target=self.run, args=(stream,), daemon=True).start()

    def run(self, stream):
        for raw in iter(stream.readline, b""):
            with self.lock:
                self.lines.append(raw.decode(errors="replace").rstrip("\n"))

    def text(self):
        with self.lock:
            return list(self.lines)

    def wait_for(self, pattern, timeout, start=0):
        """index of the first line at or after `start` matching the regex, or -1"""
        rx = re.compile(pattern)
        end = time.time() + timeout
        while time.time() < end:
            lines = self.text()
            for i in range(start, len(lines)):
                if rx.search(lines[i]):
                    return i
            time.sleep(0.05)
        return -1


class FakeContext:
    """a QAK context on a free loopback port: every line in is kept; `answer(line)` may give a reply"""

    def __init__(self, answer=None):
        self.srv = socket.socket()
        self.srv.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        self.srv.bind(("127.0.0.1", 0))
        self.srv.listen(8)
        self.port = self.srv.getsockname()[1]
        self.answer = answer
        self.lines = []
        self.lock = threading.Lock()
        threading.Thread(target=self.accept, daemon=True).start()

    def accept(self):
        while True:
            try:
                c, _ = self.srv.accept()
            except OSError:
                return
            threading.Thread(target=self.serve, args=(c,), daemon=True).start()

    def serve(self, c):
        buf = b""
        while True:
            try:
                d = c.recv(4096)
            except OSError:
                return
            if not d:
                return
            buf += d
            while b"\n" in buf:
                line, buf = buf.split(b"\n", 1)
                line = line.decode().strip()
                with self.lock:
                    self.lines.append(line)
                r = self.answer(line) if self.answer else None
                if r:
                    c.sendall((r + "\n").encode())

    def text(self):
        with self.lock:
            return list(self.lines)


PRODUCTS = {17: ("p17", 170), 99: ("p99", 600), 23: ("p23", 100)}
GET = re.compile(r"^msg\(getProduct,request,(\w+),productservice,product\((\d+)\),(\d+)\)$")


def productservice_answer(line):
    m = GET.match(line)
    if not m:
        return None
    pid = int(m.group(2))
    name, w = PRODUCTS.get(pid, ("wrong", 0))
    js = json.dumps({"productId": pid if pid in PRODUCTS else 0, "name": name, "weight": w}, separators=(",", ":"))
    return "msg(getProductAnswer,reply,productservice,%s,product('%s'),1)" % (m.group(1), js)


class Client:
    """the test actor: one TCP connection to the system's context"""

    def __init__(self, port, name="testactor"):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=30)
        self.buf = b""
        self.name = name
        self.seq = 0

    def raw(self, text):
        self.sock.sendall((text + "\n").encode())

    def send(self, msgid, msgtype, receiver, payload):
        self.seq += 1
        self.raw("msg(%s,%s,%s,%s,%s,%d)" % (msgid, msgtype, self.name, receiver, payload, self.seq))

    def readline(self, timeout=30):
        self.sock.settimeout(timeout)
        while b"\n" not in self.buf:
            d = self.sock.recv(4096)
            if not d:
                return None
            self.buf += d
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode().rstrip("\r")


def main():
    args = sys.argv[1:]
    if len(args) < 2:
        print(__doc__)
        return 2
    cargotwin, demo = args[0], args[1]
    profile = args[args.index("--profile") + 1] if "--profile" in args else None
    mqtt_peer = args[args.index("--mqtt-peer") + 1] if "--mqtt-peer" in args else None
    renamed = profile is not None
    names = {
        "actor": "holdmanager" if renamed else "cargoservice",
        "load": "loadreq" if renamed else "load_product",
        "loadp": (lambda pid: "loadreq(%d)" % pid) if renamed else (lambda pid: "product(%d)" % pid),
        "ok": (lambda s: "accepted,reply,holdmanager,testactor,accepted(%s)" % s.lower())
        if renamed else (lambda s: "loadedProduct,reply,cargoservice,testactor,slot(%s)" % s),
        "no": (lambda r: "refused,reply,holdmanager,testactor,refused(%s)" % {"overweight": "tooheavy", "unknown_product": "noproduct"}[r])
        if renamed else (lambda r: "loadRefused,reply,cargoservice,testactor,refused(%s)" % r),
        "ledon": "msg(lighton,dispatch,cargoservice,warninglight,light(1)," if renamed else "msg(led,dispatch,cargoservice,led,led(on),",
        "ledoff": "msg(lightoff,dispatch,cargoservice,warninglight,light(0)," if renamed else "msg(led,dispatch,cargoservice,led,led(off),",
    }
    tf25 = "r111111,11XX111,1111X11,11XX111,1111111,XXXXXXX"
    procs = []
    tmp = tempfile.mkdtemp(prefix="qaksys-e2e-")
    try:
        br_port = free_port()
        demo_cmd = [demo, "--port", str(br_port), "--map", tf25, "--seconds", "600"]
        br = subprocess.Popen(demo_cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(br)
        br_log = Reader(br.stderr, "demo")
        br_out = Reader(br.stdout, "demo-out")
        check(br_out.wait_for(r"^listening on", 10) >= 0, "wire_basicrobot_demo listens")
        ps = FakeContext(productservice_answer)
        dev = FakeContext()

        mqtt_args = []
        peer = None
        if mqtt_peer:
            broker = loopback_broker.start(tmp)  # accepting connections when it returns
            if broker is None:
                return loopback_broker.missing_rc()
            procs.append(broker.proc)
            mqtt_args = ["--mqtt", broker.address]
            peer = subprocess.Popen([mqtt_peer, broker.address, "unibo/qak/events"], stdin=subprocess.PIPE,
                                    stdout=subprocess.PIPE, stderr=subprocess.PIPE)
            procs.append(peer)
            peer_out = Reader(peer.stdout, "peer")
            check(peer_out.wait_for(r"^subscribed", 10) >= 0, "the MQTT peer is subscribed at the broker")

        cmd = [cargotwin, "qak-system", "--port", "0", "--basicrobot", "127.0.0.1:%d" % br_port,
               "--productservice", "127.0.0.1:%d" % ps.port, "--devices", "127.0.0.1:%d" % dev.port] + mqtt_args
        if profile:
            cmd += ["--profile", profile]
        qs = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(qs)
        qs_log = Reader(qs.stderr, "qak")
        qs_out = Reader(qs.stdout, "qak-out")
        i = qs_out.wait_for(r"^listening on \d+", 20)
        check(i >= 0, "qak-system listens")
        if i < 0:
            print("\n".join(qs_log.text()[-30:]))
            return 1
        port = int(qs_out.text()[i].split()[-1])
        check(qs_log.wait_for(r"engaged basicrobot24", 10) >= 0, "it engages basicrobot24 first")
        check(br_log.wait_for(r"in  conn \d+ msg\(engage,request,cargorobot,basicrobot,engage\(cargorobot,330\),\d+\)", 5) >= 0,
              "basicrobot24 got engage(cargorobot,330)")

        # the sonar device: a reading every 0.2 s of `dist`, over TCP to the context or over MQTT
        state = {"dist": 25.0, "run": True}
        sonar = Client(port, "sonar") if not mqtt_peer else None

        def sonar_loop():
            n = 0
            while state["run"]:
                n += 1
                line = "msg(sonardata,event,sonar,none,distance(%d),%d)" % (state["dist"], n)
                try:
                    if sonar:
                        sonar.raw(line)
                    else:
                        peer.stdin.write((line + "\n").encode())
                        peer.stdin.flush()
                except OSError:
                    return
                time.sleep(0.2)

        threading.Thread(target=sonar_loop, daemon=True).start()
        c = Client(port)

        # 4. hostile lines first: nothing answers them and the system goes on
        c.raw("this is not a message")
        c.send(names["load"], "request", "nobody", names["loadp"](17))
        check(qs_log.wait_for(r"wire_error conn \d+: \w+ at column \d+: ", 5) >= 0, "a bad line is a wire_error in the log")
        check(qs_log.wait_for(r"wire_error conn \d+: no actor nobody", 5) >= 0, "an unknown receiver is a wire_error in the log")

        # 1. accepted into SLOT1, the container seen, the job done
        c.send(names["load"], "request", names["actor"], names["loadp"](17))
        r = c.readline()
        check(r is not None and re.match(r"^msg\(%s,\d+\)$" % re.escape(names["ok"]("SLOT1")), r), "17 accepted into SLOT1: %s" % r)
        state["dist"] = 10  # a container at the port, < DFREE/2
        check(br_log.wait_for(r"msg\(moverobot,request,cargorobot,basicrobot,moverobot\(0,4\),\d+\)", 10) >= 0,
              "after 3 s of a container: moverobot(0,4) to the IOPort's pick-up cell")
        check(br_log.wait_for(r"msg\(setdirection,dispatch,cargorobot,basicrobot,dir\(down\),\d+\)", 10) >= 0,
              "setdirection(down) sent as a dispatch")
        check(br_log.wait_for(r"msg\(getrobotstate,request,cargorobot,basicrobot,getrobotstate\(cargorobot\),\d+\)", 10) >= 0,
              "the turn confirmed with getrobotstate")
        check(br_log.wait_for(r"msg\(moverobot,request,cargorobot,basicrobot,moverobot\(1,1\),\d+\)", 15) >= 0,
              "then moverobot(1,1) to SLOT1's pose")
        state["dist"] = 22  # the container is gone from the port (between DFREE/2 and DFREE)
        check(qs_log.wait_for(r"bus msg\(movedProduct,reply,cargorobot,cargoservice,result\(SLOT1\)", 30) >= 0, "the job ends: movedProduct SLOT1")
        check(br_log.wait_for(r"msg\(moverobot,request,cargorobot,basicrobot,moverobot\(0,0\),\d+\)", 5) >= 0, "and the robot went HOME")

        # 2. refusals
        c.send(names["load"], "request", names["actor"], names["loadp"](99))
        r = c.readline()
        check(r is not None and re.match(r"^msg\(%s,\d+\)$" % re.escape(names["no"]("overweight")), r), "99 refused overweight: %s" % r)
        c.send(names["load"], "request", names["actor"], names["loadp"](5))
        r = c.readline()
        check(r is not None and re.match(r"^msg\(%s,\d+\)$" % re.escape(names["no"]("unknown_product")), r), "5 refused unknown_product: %s" % r)

        # 3. a sonar fault while the robot carries 23 to SLOT2
        c.send(names["load"], "request", names["actor"], names["loadp"](23))
        r = c.readline()
        check(r is not None and re.match(r"^msg\(%s,\d+\)$" % re.escape(names["ok"]("SLOT2")), r), "23 accepted into SLOT2: %s" % r)
        mark = len(br_log.text())
        state["dist"] = 10
        check(br_log.wait_for(r"moverobot\(4,1\)", 20, mark) >= 0, "the robot carries 23 to SLOT2's pose (4,1)")
        state["dist"] = 60  # out of range (> DFREE) for 3.5 s
        time.sleep(3.6)
        state["dist"] = 22
        check(qs_log.wait_for(r"bus msg\(stop,event,cargoservice,none,stop\(out_of_range\)", 5) >= 0, "the system stopped on the fault")
        if mqtt_peer:
            check(peer_out.wait_for(r"^msg\(alarm,event,cargorobot,none,alarm\(out_of_range\),\d+\)$", 5) >= 0,
                  "the alarm event is published on the broker")
            check(peer_out.wait_for(r"^msg\(sonar_fault,event,sonarwatcher,none,fault\(out_of_range\),\d+\)$" if renamed else
                                    r"^msg\(sonar_error,event,sonarwatcher,none,sonar_error\(out_of_range\),\d+\)$", 5) >= 0,
                  "the watcher's sonar_error is published in the profile's names")
        else:
            check(br_log.wait_for(r"in  conn \d+ msg\(alarm,event,cargorobot,none,alarm\(out_of_range\),\d+\)", 5, mark) >= 0,
                  "the alarm event reached basicrobot24")
        time.sleep(0.5)
        led = dev.text()
        check(any(l.startswith(names["ledon"]) for l in led), "the LED was switched on at the devices context: %s" % led)
        check(qs_log.wait_for(r"bus msg\(movedProduct,reply,cargorobot,cargoservice,result\(SLOT2\)", 40) >= 0, "the job still ends in SLOT2")
        led = dev.text()
        check(any(l.startswith(names["ledoff"]) for l in led), "and off after the fault: %s" % led)

        # 5. basicrobot24 restarted on the same port
        br.stdin.close()
        br.wait(timeout=10)
        mark = len(qs_log.text())
        br2 = subprocess.Popen(demo_cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE)
        procs.append(br2)
        Reader(br2.stderr, "demo2")
        check(qs_log.wait_for(r"engaged basicrobot24", 15, mark) >= 0, "after basicrobot24's restart the system engages it again")

        # 6. a clean end on SIGTERM
        state["run"] = False
        qs.send_signal(signal.SIGTERM)
        try:
            rc = qs.wait(timeout=5)
        except subprocess.TimeoutExpired:
            rc = None
        check(rc == 0, "SIGTERM: exit status 0 within 5 s (got %s)" % rc)
        if failures:
            print("--- qak-system's log (last 60 lines) ---")
            print("\n".join(qs_log.text()[-60:]))
    finally:
        for p in procs:
            if p.poll() is None:
                p.terminate()
                try:
                    p.wait(timeout=5)
                except subprocess.TimeoutExpired:
                    p.kill()
        shutil.rmtree(tmp, ignore_errors=True)
    if failures:
        print("%d check(s) failed:" % len(failures))
        for f in failures:
            print("  " + f)
        return 1
    print("every check holds")
    return 0


if __name__ == "__main__":
    sys.exit(main())
