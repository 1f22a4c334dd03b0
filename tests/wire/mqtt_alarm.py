#!/usr/bin/env python3
"""The alarm over MQTT, end to end with a real broker: Debian's mosquitto on a free loopback port,
`cargotwin run FREE_ROBOT --system qak:127.0.0.1:9 --mqtt 127.0.0.1:P` (a system that declares an
mqttBroker exchanges its events there), and this script as the team's system. It drives basicrobot24
over TCP the way the course's notebooks do (course_client.py's Conn) and is an MQTT client of its
own, written here with the standard library only (MQTT 3.1.1, QoS 0), not the twin's code:
  - on the event topic it sees the twin's sonar device publish msg(sonardata,event,sonar,none,distance(D),N);
  - it engages, sends a moverobot to a far cell, publishes msg(alarm,event,pyclient,none,alarm(frommqtt),N)
    on the event topic mid-plan, and must get moverobotfailed(PLANDONE,PLANTODO) on its TCP
    connection, the robot stopped short of the target;
  - the twin's events.jsonl has the alarm as a wire_in of context "mqtt TOPIC".

usage: mqtt_alarm.py CARGOTWIN SCENARIO OUTDIR
Exit 0 when every check passed; 1 with the first failed check; 77 when mosquitto is missing
(1 with env CI set).
"""
import json
import os
import re
import signal
import socket
import struct
import subprocess
import sys
import time

sys.path.insert(0, os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(os.path.dirname(os.path.abspath(__file__)), ".."))
import course_client as cc  # noqa: E402
import loopback_broker  # noqa: E402

TOPIC = "unibo/qak/events"



def mqtt_str(s):
    b = s.encode("utf-8")
    return struct.pack("!H", len(b)) + b


def remaining_length(n):
    out = b""
    while True:
        d, n = n % 128, n // 128
        out += bytes([d | (0x80 if n else 0)])
        if not n:
            return out


class Mqtt:
    """A minimal MQTT 3.1.1 client: CONNECT, SUBSCRIBE (QoS 0), PUBLISH (QoS 0), reading PUBLISH."""

    def __init__(self, port, client_id):
        self.sock = socket.create_connection(("127.0.0.1", port), timeout=5)
        self.buf = b""
        var = mqtt_str("MQTT") + bytes([4, 0x02]) + struct.pack("!H", 60)  # level 4, clean session, keep-alive 60 s
        body = var + mqtt_str(client_id)
        self.sock.sendall(b"\x10" + remaining_length(len(body)) + body)
        kind, body = self.packet(5)
        if kind != 0x20 or body[1:2] != b"\x00":
            raise cc.Fail("mqtt: no CONNACK accepted: %r %r" % (kind, body))

    def subscribe(self, topic):
        body = struct.pack("!H", 1) + mqtt_str(topic) + b"\x00"
        self.sock.sendall(b"\x82" + remaining_length(len(body)) + body)
        while True:
            kind, body = self.packet(5)
            if kind == 0x90:
                return

    def publish(self, topic, text):
        body = mqtt_str(topic) + text.encode("utf-8")
        self.sock.sendall(b"\x30" + remaining_length(len(body)) + body)

    def read(self, n, deadline):
        while len(self.buf) < n:
            self.sock.settimeout(max(0.05, deadline - time.monotonic()))
            try:
                chunk = self.sock.recv(65536)
            except socket.timeout:
                chunk = None
            if chunk == b"":
                raise cc.Fail("mqtt: the broker closed the connection")
            if chunk is None and time.monotonic() > deadline:
                return None
            self.buf += chunk or b""
        out, self.buf = self.buf[:n], self.buf[n:]
        return out

    def packet(self, timeout_s):
        """(first byte's type bits, body) of the next packet, or (None, None) on timeout"""
        deadline = time.monotonic() + timeout_s
        h = self.read(1, deadline)
        if h is None:
            return None, None
        mult, n = 1, 0
        while True:
            b = self.read(1, deadline)[0]
            n += (b & 0x7F) * mult
            mult *= 128
            if not b & 0x80:
                break
        return h[0] & 0xF0, self.read(n, deadline) if n else b""

    def message(self, timeout_s):
        """the next PUBLISH's (topic, text), or None"""
        end = time.monotonic() + timeout_s
        while time.monotonic() < end:
            kind, body = self.packet(end - time.monotonic())
            if kind == 0x30:
                tl = struct.unpack("!H", body[:2])[0]
                return body[2:2 + tl].decode(), body[2 + tl:].decode()
        return None


def main(argv):
    if len(argv) != 3:
        print(__doc__, file=sys.stderr)
        return 2
    cargotwin, scen, out = argv
    os.makedirs(out, exist_ok=True)
    broker = loopback_broker.start(out)
    if not broker:
        return loopback_broker.missing_rc()
    mport = broker.port
    proc = None
    try:
        watch = Mqtt(mport, "pywatch-%d" % os.getpid())
        watch.subscribe(TOPIC)
        run_out = os.path.join(out, "run")
        proc, (host, port) = cc.launch([cargotwin, "run", scen, "--system", "qak:127.0.0.1:9", "--port-basicrobot", "0", "--port-productservice",
                                        "0", "--port-devices", "0", "--mqtt", "127.0.0.1:%d" % mport, "--out", run_out])
        # the twin's sonar device publishes on the event topic
        got = watch.message(20)
        cc.expect(got is not None and got[0] == TOPIC and re.fullmatch(r"msg\(sonardata,event,sonar,none,distance\(\d+(\.\d+)?\),\d+\)", got[1]),
                  "the twin publishes msg(sonardata,event,sonar,none,distance(D),N) on " + TOPIC, got)

        a = cc.Conn(host, port)
        a.send("engage", "request", cc.ME, "basicrobot", f"engage({cc.ME},330)")
        name, answerer, to, payload, line = a.reply("engage")
        cc.expect(name == "engagedone" and answerer == "engager" and to == cc.ME and payload == f"engagedone({cc.ME})",
                  f"engage -> engagedone({cc.ME}) from engager", line)
        x0, y0, _ = cc.robotstate(a, cc.ME)
        cells = cc.free_cells(cc.envmap(a))
        (fx, fy), dist = cc.far_cell(cells, (x0, y0), 4)
        a.send("moverobot", "request", cc.ME, "basicrobot", f"moverobot({fx},{fy})")
        time.sleep(1.0)
        pub = Mqtt(mport, "pyclient-%d" % os.getpid())
        alarm = "msg(alarm,event,%s,none,alarm(frommqtt),1)" % cc.ME
        pub.publish(TOPIC, alarm)
        name, answerer, to, payload, line = a.reply("moverobot interrupted by the alarm from the broker")
        m = re.fullmatch(r"moverobotfailed\((\w+),(\w+)\)", payload)
        cc.expect(name == "moverobotfailed" and answerer == "robotpos" and to == cc.ME and m,
                  "alarm on the event topic mid-plan -> moverobotfailed(PLANDONE,PLANTODO)", line)
        done, todo = m.group(1), m.group(2)
        cc.expect(re.fullmatch(r"n|[wlr]+", done) and re.fullmatch(r"[wlr]+", todo), "PLANDONE (n: nothing) and PLANTODO are moves over w l r",
                  f"{done} / {todo}")
        x, y, _ = cc.robotstate(a, cc.ME)
        cc.expect((x, y) != (fx, fy), "the robot stopped short of the target", f"pos({x},{y}) target ({fx},{fy})")
        # the plan is over: a new moverobot is served again (the alarm stopped one plan, not the robot for good)
        a.send("moverobot", "request", cc.ME, "basicrobot", f"moverobot({x0},{y0})")
        name, answerer, to, payload, line = a.reply("moverobot after the alarm")
        cc.expect(name == "moverobotdone" and to == cc.ME and payload == "moverobotdone(ok)", "moverobot after the alarm -> moverobotdone(ok)", line)
        a.close()
        proc.send_signal(signal.SIGINT)
        proc.wait(30)
        proc = None
        seen = False
        for l in open(os.path.join(run_out, "events.jsonl")):
            e = json.loads(l)
            if e.get("event") == "wire_in" and e.get("context") == "mqtt " + TOPIC and e.get("line") == alarm:
                seen = True
        cc.expect(seen, "events.jsonl has the alarm as a wire_in of context mqtt " + TOPIC, alarm)
        print("all checks passed")
        return 0
    except (cc.Fail, OSError, ValueError) as e:
        print(f"FAIL {e}", file=sys.stderr)
        return 1
    finally:
        if proc:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
        broker.stop()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
