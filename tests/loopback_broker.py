"""A mosquitto broker on loopback for the tests that go through MQTT (the test's own process
handling, shared; each test's MQTT client stays its own).

    broker = loopback_broker.start(out_dir)   # None (and a message printed) when mosquitto is missing
    broker.address                            # "127.0.0.1:PORT", accepting connections
    broker.stop()
"""
import os
import shutil
import signal
import socket
import subprocess
import time


def free_port():
    s = socket.socket()
    s.bind(("127.0.0.1", 0))
    p = s.getsockname()[1]
    s.close()
    return p


def missing_rc():
    """the exit code of a test that needs mosquitto and has none: a failure under CI, else a skip (77)"""
    return 1 if os.environ.get("CI") else 77


class Broker:
    def __init__(self, binary, out_dir):
        self.port = free_port()
        self.address = "127.0.0.1:%d" % self.port
        conf = os.path.join(out_dir, "mosquitto.conf")
        with open(conf, "w") as f:
            f.write("listener %d 127.0.0.1\nallow_anonymous true\npersistence false\n" % self.port)
        self.proc = subprocess.Popen([binary, "-c", conf], stdout=subprocess.DEVNULL,
                                     stderr=open(os.path.join(out_dir, "mosquitto.log"), "w"))
        for _ in range(100):  # until it accepts TCP
            try:
                socket.create_connection(("127.0.0.1", self.port), timeout=1).close()
                break
            except OSError:
                time.sleep(0.05)

    def stop(self):
        self.proc.send_signal(signal.SIGTERM)
        try:
            self.proc.wait(timeout=10)
        except subprocess.TimeoutExpired:
            self.proc.kill()


def start(out_dir):
    binary = shutil.which("mosquitto") or ("/usr/sbin/mosquitto" if os.path.exists("/usr/sbin/mosquitto") else None)
    if not binary:
        print("mosquitto not found (scripts/setup.sh --tests installs it)")
        return None
    return Broker(binary, out_dir)
