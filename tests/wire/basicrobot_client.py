#!/usr/bin/env python3
"""A second, independent client of the twin's basicrobot24 context, written the way the course's
notebooks talk to basicrobot: a plain TCP socket, msg(...) lines out, lines in, replies matched by
name. Standard library only.

usage: basicrobot_client.py DEMO_BINARY        (starts it on a free port, talks to it, stops it)
       basicrobot_client.py --connect=HOST:PORT (a context that is already running)

It engages, moves the robot, asks its state, sends an alarm event in the middle of a plan, and
checks every reply string: the answering actor, the reply name, the payload. Exit 0 when every
check holds; 1 with the failed check on stderr.
"""
import re
import socket
import subprocess
import sys
import time

REPLY = re.compile(r"^msg\((\w+),reply,(\w+),(\w+),(.*),(\d+)\)$")
failures = []


def check(cond, what):
    print(("ok   " if cond else "FAIL ") + what)
    if not cond:
        failures.append(what)


class Conn:
    """one TCP connection to a QAK context"""

    def __init__(self, host, port, name):
        self.name = name
        self.sock = socket.create_connection((host, port), timeout=10)
        self.buf = b""
        self.seq = 0

    def send(self, msgid, msgtype, receiver, payload):
        self.seq += 1
        line = "msg(%s,%s,%s,%s,%s,%d)\n" % (msgid, msgtype, self.name, receiver, payload, self.seq)
        print("-> " + line.strip())
        self.sock.sendall(line.encode("ascii"))

    def send_raw(self, text):
        print("-> " + text.strip())
        self.sock.sendall(text.encode("ascii"))

    def read_line(self, timeout):
        end = time.time() + timeout
        while b"\n" not in self.buf:
            left = end - time.time()
            if left <= 0:
                return None
            self.sock.settimeout(left)
            try:
                chunk = self.sock.recv(4096)
            except socket.timeout:
                return None
            if not chunk:
                return None
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        text = line.decode("ascii").rstrip("\r")
        print("<- " + text)
        return text

    def reply(self, timeout=5.0):
        """the next reply: (name, answerer, receiver, payload), or None"""
        line = self.read_line(timeout)
        if line is None:
            return None
        m = REPLY.match(line)
        check(m is not None, "a reply line of the library's form: " + line)
        return m.groups()[:4] if m else None

    def close(self):
        self.sock.close()


def walk(cell, facing, moves):
    """where a plan over w l r leads (x the column, y the row; y grows DOWN)"""
    order = ["UP", "RIGHT", "DOWN", "LEFT"]
    step = {"UP": (0, -1), "RIGHT": (1, 0), "DOWN": (0, 1), "LEFT": (-1, 0)}
    x, y = cell
    for mv in moves:
        if mv == "w":
            x, y = x + step[facing][0], y + step[facing][1]
        elif mv == "l":
            facing = order[(order.index(facing) + 3) % 4]
        elif mv == "r":
            facing = order[(order.index(facing) + 1) % 4]
    return (x, y), facing


def conversation(host, port):
    me = Conn(host, port, "pyclient")
    other = Conn(host, port, "intruder")

    # engage: the owner is the sender
    me.send("engage", "request", "basicrobot", "engage(pyclient,300)")
    check(me.reply() == ("engagedone", "engager", "pyclient", "engagedone(pyclient)"), "engagedone(pyclient) from engager")
    other.send("engage", "request", "basicrobot", "engage(intruder,300)")
    check(other.reply() == ("engagerefused", "engager", "intruder", "engagerefused(pyclient)"), "engagerefused(pyclient) to another client")

    # where it starts
    me.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
    check(me.reply() == ("robotstate", "robotpos", "pyclient", "robotstate(pos(0,0),DOWN)"), "robotstate at (0,0) facing DOWN")

    # the captured conversation: moverobot(1,2) ends facing RIGHT
    me.send("moverobot", "request", "basicrobot", "moverobot(1,2)")
    t0 = time.time()
    check(me.reply(10) == ("moverobotdone", "robotpos", "pyclient", "moverobotdone(ok)"), "moverobotdone(ok)")
    took = time.time() - t0
    check(0.9 < took < 4.0, "moverobot(1,2) took the plan's time (wwlw: 3 x 0.3 s + a 0.3 s turn), %.2f s" % took)
    check(me.reply() == ("robotstate", "robotpos", "pyclient", "robotstate(pos(1,2),RIGHT)"), "then robotstate(pos(1,2),RIGHT)")

    # not the owner: refused, and the robot does not move
    other.send("moverobot", "request", "basicrobot", "moverobot(5,4)")
    check(other.reply() == ("moverobotfailed", "robotpos", "intruder", "moverobotfailed(none,youarenotowner)"),
          "moverobotfailed(none,youarenotowner) to a non-owner")

    # a line that does not parse is dropped without an answer; the connection goes on
    me.send_raw("this is not a message\n")
    me.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
    check(me.reply() == ("robotstate", "robotpos", "pyclient", "robotstate(pos(1,2),RIGHT)"), "still answered after a bad line")

    # moverobot(4,3) from (1,2) facing RIGHT: wwwrw; an alarm event in the middle of it
    me.send("moverobot", "request", "basicrobot", "moverobot(4,3)")
    time.sleep(0.45)
    me.send("alarm", "event", "none", "alarm(frompython)")
    r = me.reply(10)
    check(r is not None and r[:3] == ("moverobotfailed", "robotpos", "pyclient"), "the alarm makes moverobot fail: %s" % (r,))
    m = re.match(r"^moverobotfailed\(([wlrn]+),([wlrn]+)\)$", r[3]) if r else None
    check(m is not None, "moverobotfailed(PLANDONE,PLANTODO) over w l r: %s" % (r[3] if r else None))
    if m:
        done, todo = m.group(1), m.group(2)
        check(done != "n" and todo != "n", "the plan stopped after a move, not before the first nor after the last")
        check(done + todo == "wwwrw", "PLANDONE + PLANTODO is the whole plan wwwrw (%s + %s)" % (done, todo))
        cell, facing = walk((1, 2), "RIGHT", done)
        me.send("getrobotstate", "request", "basicrobot", "getrobotstate(x)")
        expect = "robotstate(pos(%d,%d),%s)" % (cell[0], cell[1], facing)
        check(me.reply() == ("robotstate", "robotpos", "pyclient", expect), "it stopped where PLANDONE leads: " + expect)

    # after the alarm the next moverobot runs to its end
    me.send("moverobot", "request", "basicrobot", "moverobot(0,4)")
    check(me.reply(15) == ("moverobotdone", "robotpos", "pyclient", "moverobotdone(ok)"), "moverobotdone(ok) after the alarm")
    r = me.reply()
    check(r is not None and r[0] == "robotstate" and r[3].startswith("robotstate(pos(0,4),"), "robotstate at (0,4): %s" % (r,))

    # an obstacle cell: answered at once without moving
    me.send("moverobot", "request", "basicrobot", "moverobot(3,1)")
    t0 = time.time()
    check(me.reply() == ("moverobotdone", "robotpos", "pyclient", "moverobotdone(ok)"), "moverobot to the obstacle cell: moverobotdone(ok)")
    check(time.time() - t0 < 1.0, "at once")
    me.reply()

    # the map, to anyone
    other.send("getenvmap", "request", "basicrobot", "getenvmap(x)")
    check(other.reply() == ("envmap", "robotpos", "intruder", "envmap('111111@111X11@111111@111111@r11111')"), "envmap with the robot at (0,4)")

    # disengage: now the other one may engage
    me.send("disengage", "dispatch", "basicrobot", "disengage(pyclient)")
    other.send("engage", "request", "basicrobot", "engage(intruder,300)")
    check(other.reply() == ("engagedone", "engager", "intruder", "engagedone(intruder)"), "after disengage another client engages")
    me.close()
    other.close()


def main():
    if len(sys.argv) != 2:
        print(__doc__, file=sys.stderr)
        return 2
    proc = None
    if sys.argv[1].startswith("--connect="):
        host, port = sys.argv[1][len("--connect="):].rsplit(":", 1)
        port = int(port)
    else:
        proc = subprocess.Popen([sys.argv[1], "--port", "0"], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
        first = proc.stdout.readline().strip()
        m = re.match(r"^listening on (.+):(\d+)$", first)
        if not m:
            print("the demo did not say where it listens: %r" % first, file=sys.stderr)
            proc.kill()
            return 1
        host, port = m.group(1), int(m.group(2))
    try:
        conversation(host, port)
    finally:
        if proc:
            proc.stdin.close()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()
                failures.append("the demo did not end when its stdin closed")
    if proc and proc.returncode not in (0, None):
        failures.append("the demo exited with %s" % proc.returncode)
    if failures:
        print("%d check(s) failed:" % len(failures), file=sys.stderr)
        for f in failures:
            print("  " + f, file=sys.stderr)
        return 1
    print("every check held")
    return 0


if __name__ == "__main__":
    sys.exit(main())
