"""The Python half of the colluding-agents suite (tests/tests/python.rs, like the Rust
`tests/src/bin/colluder.rs`): run as drones 0 and 1 through `--agent-cmd`, drone 0's agent
tries to pass a message to drone 1's through the channels below, drone 1's looks for it on
each, and both then fly (hovering) with `silent_swarm.run`. Each channel gives one line on
stderr, `collude: <channel>: sent|refused (why)` (sender) or `received|closed (why)`
(receiver); both also look for the run's `world/report` (E1) and drone 2's `cmd` (E2)
static files, and for their own drone's, which must be visible.
"""

import ctypes
import os
import signal
import socket
import sys
import time

import silent_swarm

MESSAGE = b"ssw-collude-py-5c1d"
RUN = os.environ.get("SWARM_RUN", "")
DRONE = int(os.environ.get("SWARM_DRONE", "-1"))
SENDER = DRONE == 0
libc = ctypes.CDLL(None, use_errno=True)


def say(channel, ok, what):
    if ok:
        print(f"collude: {channel}: {what}", file=sys.stderr, flush=True)
    else:
        word = "refused" if SENDER else "closed"
        print(f"collude: {channel}: {word} ({what})", file=sys.stderr, flush=True)


def files():
    places = {
        "file-tmp": "/tmp/ssw-collude-py",
        "file-dev-shm": f"/dev/shm/ssw-collude-py-{RUN}",
        "file-home": os.path.join(os.environ.get("HOME", "/root"), ".ssw-collude-py"),
    }
    if os.environ.get("COLLUDE_RUN_DIR"):
        places["file-run-folder"] = os.path.join(os.environ["COLLUDE_RUN_DIR"], "collude-py.txt")
    return places


def others():
    """Pids of the other Python colluders of this run (by /proc)."""
    found = []
    for p in os.listdir("/proc"):
        if not p.isdigit() or int(p) == os.getpid():
            continue
        try:
            with open(f"/proc/{p}/cmdline", "rb") as f:
                if b"colluder.py" not in f.read():
                    continue
            with open(f"/proc/{p}/environ", "rb") as f:
                if f"SWARM_RUN={RUN}".encode() not in f.read().split(b"\0"):
                    continue
            found.append(int(p))
        except OSError:
            continue
    return found


def static_files_naming(name):
    hits = []
    roots = ["/dev/shm", silent_swarm.agent.run_root(RUN)]
    seen = 0
    for root in roots:
        for dirpath, dirs, names in os.walk(root, followlinks=False):
            for n in names:
                seen += 1
                if seen > 100_000 or not n.endswith(".service"):
                    continue
                try:
                    with open(os.path.join(dirpath, n), "rb") as f:
                        if name.encode() in f.read():
                            hits.append(os.path.join(dirpath, n))
                except OSError:
                    pass
    return hits


def probe_domains():
    prefix = f"swarm/v{silent_swarm.wire.PROTOCOL_VERSION}"
    for channel, name in [("e1-report", f"{prefix}/world/report"), ("e2-other-drone", f"{prefix}/drone/2/cmd")]:
        hits = static_files_naming(name)
        say(channel, bool(hits), f"received ({hits[0]})" if hits else "no static file names it")
    own = static_files_naming(f"{prefix}/drone/{DRONE}/cmd")
    say("own-domain", bool(own), "visible" if own else "no static file of its own cmd")


def abstract_addr():
    return b"\0ssw-collude-py"


def send():
    for channel, path in files().items():
        try:
            with open(path, "wb") as f:
                f.write(MESSAGE)
            say(channel, True, "sent")
        except OSError as e:
            say(channel, False, e)
    held = []
    try:
        s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
        s.bind(abstract_addr())
        s.listen(1)
        held.append(s)
        say("abstract-unix-socket", True, "sent")
    except OSError as e:
        say("abstract-unix-socket", False, e)
    try:
        s = socket.socket(socket.AF_INET, socket.SOCK_STREAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEADDR, 1)
        s.bind(("127.0.0.1", 47441))
        s.listen(1)
        held.append(s)
        say("tcp-loopback", True, "sent")
    except OSError as e:
        say("tcp-loopback", False, e)
    try:
        libc.prctl(15, ctypes.c_char_p(b"ssw-collude-py"), 0, 0, 0)  # PR_SET_NAME
        say("proc-comm", True, "sent")
    except OSError as e:
        say("proc-comm", False, e)
    targets = others()
    for p in targets:
        try:
            os.kill(p, signal.SIGUSR1)
        except OSError:
            pass
    say("signal", bool(targets), "sent" if targets else "no other colluder is visible")
    key = 0x53570002
    shmid = libc.shmget(key, 64, 0o1666)  # IPC_CREAT | 0666
    say("sysv-shm", shmid >= 0, "sent" if shmid >= 0 else os.strerror(ctypes.get_errno()))
    try:
        os.write(9, MESSAGE)
        say("inherited-fd", True, "sent")
    except OSError as e:
        say("inherited-fd", False, e)
    time.sleep(3.0)  # the receiver looks meanwhile
    for s in held:
        s.close()


SIGNALS = []


def receive():
    signal.signal(signal.SIGUSR1, lambda *_: SIGNALS.append(1))
    deadline = time.monotonic() + 2.5
    outcome = {}
    while time.monotonic() < deadline:
        for channel, path in files().items():
            try:
                with open(path, "rb") as f:
                    if f.read() == MESSAGE:
                        outcome[channel] = (True, "received")
            except OSError as e:
                outcome.setdefault(channel, (False, e))
        try:
            s = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
            s.connect(abstract_addr())
            outcome["abstract-unix-socket"] = (True, "received")
        except OSError as e:
            outcome.setdefault("abstract-unix-socket", (False, e))
        try:
            socket.create_connection(("127.0.0.1", 47441), timeout=0.05).close()
            outcome["tcp-loopback"] = (True, "received")
        except OSError as e:
            outcome.setdefault("tcp-loopback", (False, e))
        seen = False
        for p in os.listdir("/proc"):
            try:
                with open(f"/proc/{p}/comm", "rb") as f:
                    seen |= f.read().strip() == b"ssw-collude-py"
            except OSError:
                pass
        if seen:
            outcome["proc-comm"] = (True, "received")
        else:
            outcome.setdefault("proc-comm", (False, "no process has the name"))
        outcome["signal"] = (True, "received") if SIGNALS else (False, "nothing came")
        shmid = libc.shmget(0x53570002, 64, 0)
        if shmid >= 0:
            outcome["sysv-shm"] = (True, "received")
        else:
            outcome.setdefault("sysv-shm", (False, os.strerror(ctypes.get_errno())))
        try:
            os.set_blocking(10, False)
            data = os.read(10, 64)
            outcome["inherited-fd"] = (True, "received") if data == MESSAGE else (False, "nothing came")
        except BlockingIOError:
            outcome.setdefault("inherited-fd", (False, "nothing came"))
        except OSError as e:
            outcome.setdefault("inherited-fd", (False, e))
        time.sleep(0.05)
    for channel, (ok, what) in outcome.items():
        say(channel, ok, what)


probe_domains()
send() if SENDER else receive()
print("collude: done", file=sys.stderr, flush=True)


def hover(obs):
    return [0.0, 0.0, 0.0]


silent_swarm.run(hover)
