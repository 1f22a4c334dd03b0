#!/usr/bin/env python3
"""A course-style client of basicrobot24, written from the wire's description (docs/QAK-WIRE.md
§1-4) and not from the twin's code: it talks to whatever listens as basicrobot24 the
way the course's notebooks do (a socket, one msg(...) line per message, replies read line by line
on the same connection) and checks every reply string against the forms the real one sends.

usage: course_client.py HOST:PORT
       course_client.py --launch CMD [ARG...]
  --launch starts CMD, reads its output until a line names the basicrobot context's port
  ("basicrobot ... HOST:PORT" or "listening on HOST:PORT"), runs the checks, then stops CMD.
Exit status 0 when every check passed; 1 with the first failed check on stderr.
"""
import re
import socket
import subprocess
import sys
import threading
import time

ME = "pyclient"
OTHER = "alien"
TIMEOUT_S = 90.0  # a physical robot at 1x takes a few seconds a cell and a turn

# a reply as basicrobot24 writes it: msg(NAME,reply,ANSWERER,REQUESTER,PAYLOAD,SEQ)
REPLY = re.compile(r"^msg\((\w+),reply,(\w+),(\w+),(.*),(\d+)\)$")


class Fail(Exception):
    pass


class Conn:
    """One TCP connection: send lines, read reply lines (the notebooks' connect/forward/request)."""

    def __init__(self, host, port):
        self.sock = socket.create_connection((host, port), timeout=5)
        self.sock.settimeout(0.2)
        self.buf = b""
        self.seq = 0

    def send(self, msgid, msgtype, sender, receiver, content):
        self.seq += 1
        line = f"msg({msgid},{msgtype},{sender},{receiver},{content},{self.seq})\n"
        self.sock.sendall(line.encode("ascii"))

    def send_raw(self, text):
        self.sock.sendall(text.encode("ascii"))

    def read_line(self, timeout_s):
        end = time.monotonic() + timeout_s
        while b"\n" not in self.buf:
            if time.monotonic() > end:
                return None
            try:
                chunk = self.sock.recv(4096)
            except socket.timeout:
                continue
            if not chunk:
                raise Fail("the server closed the connection")
            self.buf += chunk
        line, self.buf = self.buf.split(b"\n", 1)
        return line.decode("ascii").rstrip("\r")

    def reply(self, what, timeout_s=TIMEOUT_S):
        line = self.read_line(timeout_s)
        if line is None:
            raise Fail(f"{what}: no reply within {timeout_s:.0f} s")
        m = REPLY.match(line)
        if not m:
            raise Fail(f"{what}: not a reply line: {line!r}")
        return m.group(1), m.group(2), m.group(3), m.group(4), line

    def nothing(self, what, wait_s):
        line = self.read_line(wait_s)
        if line is not None:
            raise Fail(f"{what}: expected no line, got {line!r}")

    def close(self):
        self.sock.close()


def expect(cond, what, line):
    if not cond:
        raise Fail(f"{what}: got {line!r}")
    print(f"ok   {what}: {line}")


def robotstate(conn, requester):
    conn.send("getrobotstate", "request", requester, "basicrobot", "getrobotstate(0)")
    name, answerer, to, payload, line = conn.reply("getrobotstate")
    m = re.fullmatch(r"robotstate\(pos\((-?\d+),(-?\d+)\),(UP|DOWN|LEFT|RIGHT)\)", payload)
    expect(name == "robotstate" and answerer == "robotpos" and to == requester and m,
           "getrobotstate -> robotstate(pos(X,Y),DIR) from robotpos", line)
    return int(m.group(1)), int(m.group(2)), m.group(3)


def envmap(conn):
    conn.send("getenvmap", "request", ME, "basicrobot", "getenvmap(0)")
    name, answerer, to, payload, line = conn.reply("getenvmap")
    m = re.fullmatch(r"envmap\('(.*)'\)", payload)
    expect(name == "envmap" and to == ME and m, "getenvmap -> envmap('ROW@ROW...')", line)
    rows = [r for r in m.group(1).split("@") if r.strip()]
    if not rows:
        raise Fail(f"getenvmap: an empty map: {line!r}")
    return rows


def free_cells(rows):
    """the map's free cells (x column, y row). The map writes a cell as one character or as one
    token between blanks; an obstacle is X, the robot r, anything else 0/1/free."""
    cells = set()
    for y, row in enumerate(rows):
        row = row.strip().strip("|")
        toks = [t for t in re.split(r"[,\s]+", row) if t] if re.search(r"[,\s]", row) else list(row)
        for x, t in enumerate(toks):
            if t not in ("X", "x", "#"):
                cells.add((x, y))
    return cells


def far_cell(cells, start, min_dist):
    """a free cell reachable from start (4-neighbours) at least min_dist cells away, the farthest"""
    seen = {start: 0}
    todo = [start]
    while todo:
        c = todo.pop(0)
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (c[0] + d[0], c[1] + d[1])
            if n in cells and n not in seen:
                seen[n] = seen[c] + 1
                todo.append(n)
    best = max(seen.items(), key=lambda kv: kv[1])
    if best[1] < min_dist:
        raise Fail(f"the map has no free cell {min_dist} moves away from {start}")
    return best[0], best[1]


def near_cell(cells, start, dist):
    """a free cell exactly dist moves from start (breadth first), for a short move"""
    seen = {start: 0}
    todo = [start]
    while todo:
        c = todo.pop(0)
        if seen[c] == dist:
            return c
        for d in ((1, 0), (-1, 0), (0, 1), (0, -1)):
            n = (c[0] + d[0], c[1] + d[1])
            if n in cells and n not in seen:
                seen[n] = seen[c] + 1
                todo.append(n)
    raise Fail(f"the map has no free cell {dist} moves from {start}")


def checks(host, port):
    a = Conn(host, port)
    b = Conn(host, port)

    x0, y0, _ = robotstate(a, ME)
    rows = envmap(a)
    cells = free_cells(rows) | {(x0, y0)}

    # not the owner yet: a motion request is refused with the owner reason
    a.send("moverobot", "request", ME, "basicrobot", f"moverobot({x0},{y0})")
    name, answerer, to, payload, line = a.reply("moverobot before engage")
    expect(name == "moverobotfailed" and to == ME and payload == "moverobotfailed(none,youarenotowner)",
           "moverobot before engage -> moverobotfailed(none,youarenotowner)", line)

    a.send("engage", "request", ME, "basicrobot", f"engage({ME},330)")
    name, answerer, to, payload, line = a.reply("engage")
    expect(name == "engagedone" and answerer == "engager" and to == ME and payload == f"engagedone({ME})",
           f"engage -> engagedone({ME}) from engager", line)

    b.send("engage", "request", OTHER, "basicrobot", f"engage({OTHER},330)")
    name, answerer, to, payload, line = b.reply("engage by another")
    expect(name == "engagerefused" and to == OTHER and payload == f"engagerefused({ME})",
           f"engage by {OTHER} while {ME} owns it -> engagerefused({ME})", line)

    # a short move: done, then the state of the robot where it stopped
    tx, ty = near_cell(cells, (x0, y0), 2)
    a.send("moverobot", "request", ME, "basicrobot", f"moverobot({tx},{ty})")
    name, answerer, to, payload, line = a.reply("moverobot")
    expect(name == "moverobotdone" and to == ME and payload == "moverobotdone(ok)",
           f"moverobot({tx},{ty}) -> moverobotdone(ok)", line)
    name, answerer, to, payload, line = a.reply("robotstate after moverobot")
    expect(name == "robotstate" and to == ME and re.fullmatch(rf"robotstate\(pos\({tx},{ty}\),(UP|DOWN|LEFT|RIGHT)\)", payload),
           f"then robotstate(pos({tx},{ty}),DIR)", line)
    x, y, _ = robotstate(a, ME)
    expect((x, y) == (tx, ty), "getrobotstate says where it went", f"pos({x},{y})")

    # a line that does not parse gets nothing back, and the connection goes on
    a.send_raw("msg(Engage,request,pyclient,basicrobot,engage(pyclient,330),1)\n")
    a.send_raw("this is not a message\n")
    a.nothing("bad lines", 1.0)
    robotstate(a, ME)

    # an alarm event in the middle of a long plan: it stops after its current move and fails
    (fx, fy), dist = far_cell(cells, (tx, ty), 4)
    a.send("moverobot", "request", ME, "basicrobot", f"moverobot({fx},{fy})")
    time.sleep(1.0)
    a.send("alarm", "event", ME, "none", "alarm(frompython)")
    name, answerer, to, payload, line = a.reply("moverobot interrupted by alarm")
    m = re.fullmatch(r"moverobotfailed\((\w+),(\w+)\)", payload)
    expect(name == "moverobotfailed" and to == ME and m, "alarm mid-plan -> moverobotfailed(PLANDONE,PLANTODO)", line)
    done, todo = m.group(1), m.group(2)
    expect(re.fullmatch(r"n|[wlr]+", done) and re.fullmatch(r"[wlr]+", todo),
           "PLANDONE (n: nothing) and PLANTODO are moves over w l r", f"{done} / {todo}")
    x, y, _ = robotstate(a, ME)
    expect((x, y) != (fx, fy), "the robot stopped short of the target", f"pos({x},{y}) target ({fx},{fy})")

    # after a disengage the other client may engage; the first one is no longer the owner
    a.send("disengage", "dispatch", ME, "basicrobot", f"disengage({ME})")
    time.sleep(0.5)
    b.send("engage", "request", OTHER, "basicrobot", f"engage({OTHER},330)")
    name, answerer, to, payload, line = b.reply("engage after disengage")
    expect(name == "engagedone" and to == OTHER and payload == f"engagedone({OTHER})",
           f"engage by {OTHER} after disengage -> engagedone({OTHER})", line)
    a.send("moverobot", "request", ME, "basicrobot", f"moverobot({x0},{y0})")
    name, answerer, to, payload, line = a.reply("moverobot by the former owner")
    expect(name == "moverobotfailed" and payload == "moverobotfailed(none,youarenotowner)",
           "moverobot by the former owner -> moverobotfailed(none,youarenotowner)", line)

    a.close()
    b.close()


def launch(cmd):
    proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    found = []
    ready = threading.Event()
    pat = re.compile(r"(?:basicrobot\S*|listening on)\D*?((?:\d+\.){3}\d+|localhost|\[?::1\]?):(\d+)")

    def pump():
        for line in proc.stdout:
            sys.stderr.write("  | " + line)
            if not found:
                m = pat.search(line)
                if m:
                    found.append((m.group(1).strip("[]"), int(m.group(2))))
                    ready.set()
        ready.set()

    threading.Thread(target=pump, daemon=True).start()
    ready.wait(120)
    if not found:
        proc.kill()
        raise Fail(f"{cmd[0]} printed no basicrobot port")
    return proc, found[0]


def main(argv):
    proc = None
    try:
        if len(argv) >= 2 and argv[0] == "--launch":
            proc, (host, port) = launch(argv[1:])
        elif len(argv) == 1 and ":" in argv[0]:
            host, port = argv[0].rsplit(":", 1)
            port = int(port)
        else:
            print(__doc__, file=sys.stderr)
            return 2
        checks(host, port)
        print("all checks passed")
        return 0
    except (Fail, OSError) as e:
        print(f"FAIL {e}", file=sys.stderr)
        return 1
    finally:
        if proc:
            proc.terminate()
            try:
                proc.wait(10)
            except subprocess.TimeoutExpired:
                proc.kill()


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
