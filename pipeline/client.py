"""Hand a command to the warm server, when one is running for this code (``pipeline.server``).

A command (``python -m pipeline ...``) spends 1.5-2 s importing Hydra, pandas, DART, numba and
the Rerun SDK before its first step; a 40 deg turn then simulates in 0.2 s. A warm server has
imported all of it once; a command that finds one for the same code, interpreter and settings
hands it its arguments, working directory, environment and its stdin, stdout and stderr, and
the server runs the command in a process forked for it. The command prints what it would print,
writes what it would write and exits with the same status; signals sent to this process go to
it, and if this process dies, it is killed.

This module is imported before anything else by every command, so it uses the standard
library only, and finding no server costs a few file stats.
"""

from __future__ import annotations

import hashlib
import json
import os
import signal
import socket
import struct
import sys
import sysconfig
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
ENV_SWITCH = "FRTV_SERVER"  # "off": never hand commands to a server
ENV_DIR = "FRTV_SERVER_DIR"  # where servers put their sockets (default: per user, private)
_PACKAGES = ("pipeline", "frtv_dart", "hydra_plugins")
# Settings read when modules are imported or the interpreter starts (the streams' encoding,
# the plotting back end): a server started under other ones would differ.
_ENV_PREFIXES = ("PYTHON", "NUMBA_", "OMP_", "OPENBLAS_", "MKL_", "MPL", "LANG", "LC_")
# Signals the command gets as it would in the terminal (to its whole group), or alone.
SIGNALS_TO_GROUP = (signal.SIGINT, signal.SIGQUIT)
SIGNALS_TO_COMMAND = (signal.SIGTERM, signal.SIGHUP)


def server_dir() -> Path:
    """The folder of this user's server sockets: ``$FRTV_SERVER_DIR``, else private to the user
    in ``$XDG_RUNTIME_DIR`` or ``/tmp``."""
    if os.environ.get(ENV_DIR):
        return Path(os.environ[ENV_DIR])
    base = os.environ.get("XDG_RUNTIME_DIR") or os.environ.get("TMPDIR") or "/tmp"
    return Path(base) / f"frtv-dart-{os.getuid()}"


def fingerprint() -> str:
    """What a server's imported code depends on: the interpreter, its flags, the settings read
    at import, and every source file of the project (path, size, modification time), and the
    installed packages (their folder changes when one is installed or removed)."""
    digest = hashlib.sha256()
    # The interpreter's real file and the environment's prefix: venv/bin/python and python3
    # are one interpreter.
    parts = [os.path.realpath(sys.executable), sys.prefix, sys.version, repr(sys.flags),
             repr(sys.warnoptions), repr(sorted(sys._xoptions.items())), str(ROOT),
             sysconfig.get_path("purelib")]
    parts += [f"{k}={v}" for k, v in sorted(os.environ.items()) if k.startswith(_ENV_PREFIXES)]
    try:
        parts.append(str(os.stat(sysconfig.get_path("purelib")).st_mtime_ns))
    except OSError:
        pass
    for package in _PACKAGES:
        for folder, subfolders, files in os.walk(ROOT / package):
            subfolders[:] = sorted(d for d in subfolders if d != "__pycache__")
            for name in sorted(files):
                if name.endswith(".py"):
                    stat = os.stat(os.path.join(folder, name))
                    parts.append(f"{folder}/{name}:{stat.st_size}:{stat.st_mtime_ns}")
    for part in parts:
        digest.update(part.encode("utf-8", "surrogateescape") + b"\0")
    return digest.hexdigest()[:24]


def socket_path(key: str | None = None) -> Path:
    """The socket of the server for this code (``key``: its fingerprint)."""
    return server_dir() / f"{key or fingerprint()}.sock"


def _private(folder: Path) -> bool:
    """Whether ``folder`` is this user's alone (a server there runs anything it is sent)."""
    try:
        stat = os.stat(folder)
    except OSError:
        return False
    return stat.st_uid == os.getuid() and not stat.st_mode & 0o077


def _standard_fds() -> list[int]:
    """Descriptors 0-2 as this process has them; /dev/null for any that is closed."""
    fds = []
    for fd in (0, 1, 2):
        try:
            os.fstat(fd)
            fds.append(fd)
        except OSError:
            fds.append(os.open(os.devnull, os.O_RDWR))
    return fds


def run_on_server(argv: list[str] | None = None) -> int | None:
    """Run this command on the warm server for this code and return its exit status; None when
    there is none (or it stopped before starting the command): the caller then runs it."""
    if os.environ.get(ENV_SWITCH, "").lower() in ("off", "0", "false", "no"):
        return None
    path = socket_path()
    if not path.exists() or not _private(path.parent):
        return None
    connection = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    try:
        connection.connect(str(path))
    except OSError:  # a server that died without cleaning up
        connection.close()
        return None
    umask = os.umask(0)
    os.umask(umask)
    try:
        cwd = os.getcwd()
    except OSError:  # a folder removed under the caller: let the command say so itself
        connection.close()
        return None
    request = json.dumps({"argv": list(sys.argv if argv is None else argv), "cwd": cwd,
                          "executable": sys.executable,
                          "env": dict(os.environ), "path": list(sys.path),
                          "umask": umask}).encode("utf-8", "surrogateescape")
    def forward(signum, _frame):  # from now on, as soon as the command runs, it gets them
        try:
            connection.sendall(f"signal {signum}\n".encode())
        except OSError:
            pass
    previous = {signum: signal.signal(signum, forward)
                for signum in SIGNALS_TO_GROUP + SIGNALS_TO_COMMAND}
    try:
        socket.send_fds(connection, [struct.pack("!I", len(request))], _standard_fds())
        connection.sendall(request)
        replies = connection.makefile("rb")
        started = replies.readline().startswith(b"started ")
    except OSError:
        started = False
    try:
        return _wait_for(replies) if started else None  # None: nothing ran, the caller runs it
    finally:
        connection.close()
        for signum, handler in previous.items():  # this process's own handlers again
            signal.signal(signum, handler)


def _wait_for(replies) -> int:
    """Wait for the command's end; return its status (or die of its signal)."""
    line = replies.readline().decode().split()
    if len(line) == 2 and line[0] == "exit":
        return int(line[1])
    if len(line) == 2 and line[0] == "killed":  # end as the command did, by its signal
        signum = int(line[1])
        signal.signal(signum, signal.SIG_DFL)
        os.kill(os.getpid(), signum)
        return 128 + signum
    print("error: the warm server stopped while running this command", file=sys.stderr)
    return 1


def main() -> None:
    """``python -m pipeline`` and the ``frtv-pipeline`` script: on the warm server for this
    code if one is running, else here."""
    status = run_on_server()
    if status is not None:
        sys.exit(status)
    from pipeline.app import entry
    entry()
