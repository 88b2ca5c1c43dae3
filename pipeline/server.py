"""The warm server: commands run in processes forked from one that has imported everything.

``python -m pipeline.server start [--idle-min M]`` starts one for this code in the background
and returns once it is ready; ``stop`` stops this user's servers; ``status`` lists them.
While one runs, every ``python -m pipeline ...`` of the same code, interpreter and settings is
handed to it (``pipeline.client``) and starts warm: Hydra, pandas, DART, the compiled force
element, the Rerun and MCAP sinks and the report's plotting are imported already. Nothing else
changes: each command gets its own process, forked for it, with the caller's arguments, working
directory, environment, umask and terminal, and its exit status goes back to the caller.

A server serves only the code it imported: the socket is named by a fingerprint of the
interpreter, its settings and every source file, so a command run after an edit does not find
it and starts cold, and the server exits within seconds of seeing its code changed. It also
exits after ``--idle-min`` minutes without a command. ``FRTV_SERVER=off`` makes commands
ignore any server.
"""

from __future__ import annotations

import argparse
import atexit
import fcntl
import io
import json
import os
import select
import signal
import socket
import struct
import sys
import time
import traceback
from pathlib import Path

from pipeline import client

_CHECK_CODE_S = 5.0  # how often the server looks for edited source files
# Whether the interpreter's streams are unbuffered (-u, PYTHONUNBUFFERED), as the callers'
# are: the fingerprint holds PYTHON* settings.
_UNBUFFERED = bool(getattr(sys.__stdout__, "write_through", False))
_serving = False  # set in a command's process forked by the server


def serving() -> bool:
    """Whether this process is a command run by the warm server."""
    return _serving


def warm_up() -> None:
    """Import what any command needs, and load the compiled force element."""
    from pipeline import app, forkpool, preflight  # noqa: F401  (Hydra and the config)
    # DART, the kernel, the sinks' modules, the simulate stage. Not a recording: Rerun's SDK
    # must not have one open in a process that forks.
    forkpool.warm_up()
    from pipeline.stages import fit, index, report, study  # noqa: F401  (pandas, matplotlib)


def _recv_exactly(connection: socket.socket, size: int) -> bytes:
    chunks, left = [], size
    while left:
        chunk = connection.recv(min(left, 1 << 16))
        if not chunk:
            raise EOFError("the command's caller went away")
        chunks.append(chunk)
        left -= len(chunk)
    return b"".join(chunks)


def _reopen_standard_streams() -> None:
    """New sys.stdin/stdout/stderr on descriptors 0-2, buffered as Python buffers them (the
    server runs with the callers' interpreter flags: unbuffered if they are)."""
    encoding = sys.stdout.encoding if sys.stdout else "utf-8"
    unbuffered = _UNBUFFERED
    sys.stdin = open(0, encoding=encoding, closefd=False)  # noqa: SIM115
    sys.stdout = io.TextIOWrapper(open(1, "wb", buffering=0 if unbuffered else -1,  # noqa: SIM115
                                       closefd=False),
                                  encoding=encoding, line_buffering=os.isatty(1),
                                  write_through=unbuffered)
    sys.stderr = io.TextIOWrapper(open(2, "wb", buffering=0, closefd=False),  # noqa: SIM115
                                  encoding=encoding, errors="backslashreplace",
                                  line_buffering=True, write_through=unbuffered)


def _exit_status(exc: SystemExit) -> int:
    code = exc.code
    if code is None:
        return 0
    if isinstance(code, int):
        return code
    print(code, file=sys.stderr)
    return 1


def _run_command(request: dict, fds: list[int]) -> None:
    """In the command's own process: become the caller's command, run it, exit as it exits
    (never returns: nothing may fall back into the server's loop)."""
    try:
        _become_and_run(request, fds)
    except BaseException:  # noqa: BLE001  (a failure before the command ran: say so, exit)
        traceback.print_exc()
    _flush()
    os._exit(1)


def _become_and_run(request: dict, fds: list[int]) -> None:
    global _serving
    _serving = True
    os.setpgid(0, 0)
    for target, fd in enumerate(fds):
        os.dup2(fd, target)
        os.close(fd)
    os.chdir(request["cwd"])
    os.environ.clear()
    os.environ.update(request["env"])
    time.tzset()  # the caller's TZ, if it has one
    os.umask(request["umask"])
    sys.argv = request["argv"]
    sys.path[:] = request["path"]
    sys.executable = request["executable"]
    signal.signal(signal.SIGINT, signal.default_int_handler)
    for signum in (signal.SIGTERM, signal.SIGHUP, signal.SIGQUIT, signal.SIGCHLD):
        signal.signal(signum, signal.SIG_DFL)
    _reopen_standard_streams()
    status = 0
    try:
        from pipeline.app import entry
        entry()
    except SystemExit as exc:
        status = _exit_status(exc)
    except KeyboardInterrupt:
        traceback.print_exc()
        _flush()
        signal.signal(signal.SIGINT, signal.SIG_DFL)
        os.kill(os.getpid(), signal.SIGINT)  # end as Python ends on Ctrl-C
    except BaseException:  # noqa: BLE001  (reported as Python reports it)
        traceback.print_exc()
        status = 1
    atexit._run_exitfuncs()  # what Python runs at exit, as a cold command would
    _flush()
    os._exit(status)


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError):
            pass


def _supervise(connection: socket.socket) -> None:
    """In a process of its own: receive a command, fork it, pass signals on, report its end;
    kill it (and its workers) if the caller goes away."""
    for signum in (signal.SIGTERM, signal.SIGINT, signal.SIGCHLD):
        signal.signal(signum, signal.SIG_DFL)
    try:
        header, fds, _flags, _addr = socket.recv_fds(connection, 4, 3)
        request = json.loads(_recv_exactly(connection, struct.unpack("!I", header)[0])
                             .decode("utf-8", "surrogateescape"))
    except (OSError, EOFError, ValueError, struct.error):
        os._exit(1)
    pid = os.fork()
    if pid == 0:
        connection.close()
        _run_command(request, fds)
    try:
        os.setpgid(pid, pid)  # as a shell does: the group exists whichever process runs first
    except OSError:
        pass
    for fd in fds:
        os.close(fd)
    connection.sendall(f"started {pid}\n".encode())
    print(f"{time.strftime('%H:%M:%S')} command {pid} in {request['cwd']}: "
          f"{' '.join(request['argv'][1:])}", flush=True)  # into the server's log
    ended = os.pidfd_open(pid)
    while True:
        ready, _, _ = select.select([connection, ended], [], [])
        if ended in ready:
            _, status = os.waitpid(pid, 0)
            reply = (f"killed {os.WTERMSIG(status)}" if os.WIFSIGNALED(status)
                     else f"exit {os.WEXITSTATUS(status)}")
            try:
                connection.sendall(f"{reply}\n".encode())
            except OSError:
                pass
            os._exit(0)
        try:
            data = connection.recv(256)
        except OSError:
            data = b""
        if not data:  # the caller died: so does its command, with all it started
            _kill_group(pid, signal.SIGKILL)
            os.waitpid(pid, 0)
            os._exit(0)
        for line in data.decode().splitlines():
            words = line.split()
            if len(words) == 2 and words[0] == "signal" and words[1].isdigit():
                signum = int(words[1])
                if signum in client.SIGNALS_TO_GROUP:
                    _kill_group(pid, signum)
                else:
                    _kill(pid, signum)


def _kill_group(pid: int, signum: int) -> None:
    try:
        os.killpg(pid, signum)
    except OSError:
        _kill(pid, signum)


def _kill(pid: int, signum: int) -> None:
    try:
        os.kill(pid, signum)
    except OSError:
        pass


def _peer_is_us(connection: socket.socket) -> bool:
    credentials = connection.getsockopt(socket.SOL_SOCKET, socket.SO_PEERCRED,
                                        struct.calcsize("3i"))
    _pid, uid, _gid = struct.unpack("3i", credentials)
    return uid == os.getuid()


def serve(idle_s: float, key: str, ready_fd: int | None = None) -> None:
    """Warm up, then fork a supervisor for every command until idle for ``idle_s`` seconds,
    stopped (SIGTERM) or out of date (a source file changed). Writes "ok" to ``ready_fd`` and
    closes it once commands can find it."""
    warm_up()
    folder = client.server_dir()
    path, pid_file = client.socket_path(key), folder / f"{key}.pid"
    listener = socket.socket(socket.AF_UNIX, socket.SOCK_STREAM)
    staging = folder / f".{key}.{os.getpid()}.sock"
    listener.bind(str(staging))
    listener.listen(16)
    pid_file.write_text(json.dumps({"pid": os.getpid(), "root": str(client.ROOT),
                                    "python": sys.executable, "started": time.time(),
                                    "idle_s": idle_s}) + "\n")
    os.replace(staging, path)  # commands find it only once it accepts them
    own_pid = os.getpid()
    if ready_fd is not None:
        os.write(ready_fd, b"ok")
        os.close(ready_fd)
    print(f"{time.strftime('%H:%M:%S')} warm server {own_pid} ready for {client.ROOT}",
          flush=True)

    def stop(_signum, _frame):
        raise SystemExit(0)
    signal.signal(signal.SIGTERM, stop)
    signal.signal(signal.SIGINT, stop)
    supervisors: set[int] = set()
    last_active = next_check = time.monotonic()
    try:
        while True:
            ready, _, _ = select.select([listener], [], [], 1.0)
            supervisors -= _reaped(supervisors)
            now = time.monotonic()
            if supervisors:
                last_active = now
            if ready:
                connection, _ = listener.accept()
                last_active = now
                if not _peer_is_us(connection):
                    connection.close()
                    continue
                pid = os.fork()
                if pid == 0:
                    try:
                        listener.close()
                        _supervise(connection)
                    finally:  # whatever happens, this process does not go on serving
                        os._exit(1)
                connection.close()
                supervisors.add(pid)
            elif now - last_active > idle_s:
                print(f"{time.strftime('%H:%M:%S')} idle for {idle_s:g} s: exiting", flush=True)
                return
            if now >= next_check:
                next_check = now + _CHECK_CODE_S
                if client.fingerprint() != key:  # commands no longer find this server
                    print(f"{time.strftime('%H:%M:%S')} the code changed: exiting", flush=True)
                    return
    finally:
        if os.getpid() == own_pid:
            for own in (path, pid_file):
                _unlink_if_ours(own, own_pid)


def _reaped(pids: set[int]) -> set[int]:
    done = set()
    for pid in pids:
        try:
            if os.waitpid(pid, os.WNOHANG)[0] == pid:
                done.add(pid)
        except ChildProcessError:
            done.add(pid)
    return done


def _unlink_if_ours(path: Path, own_pid: int) -> None:
    """Remove a socket or pid file unless a newer server has replaced it."""
    pid_file = path.with_suffix(".pid")
    try:
        if json.loads(pid_file.read_text())["pid"] != own_pid:
            return
    except (OSError, ValueError, KeyError):
        pass
    path.unlink(missing_ok=True)


def _servers() -> list[dict]:
    """This user's servers, from their pid files: whether each is alive, and current."""
    folder = client.server_dir()
    found = []
    key = client.fingerprint()
    for pid_file in sorted(folder.glob("*.pid")) if folder.is_dir() else []:
        try:
            info = json.loads(pid_file.read_text())
        except (OSError, ValueError):
            continue
        info["key"] = pid_file.stem
        info["current"] = pid_file.stem == key
        info["alive"] = _is_server(info["pid"])
        found.append(info)
    return found


def _is_server(pid: int) -> bool:
    """Whether ``pid`` is a running warm server (not another process that got its number)."""
    try:
        return _alive(pid) and b"pipeline.server" in Path(f"/proc/{pid}/cmdline").read_bytes()
    except OSError:
        return False


def _clean_up_after_dead_servers() -> None:
    """Remove the socket and pid file of servers that were killed without cleaning up, and
    the logs of servers no longer running."""
    folder = client.server_dir()
    for info in _servers():
        if not info["alive"]:
            for suffix in (".sock", ".pid"):
                (folder / f"{info['key']}{suffix}").unlink(missing_ok=True)
    keep = {info["key"] for info in _servers()} | {client.fingerprint()}
    for leftover in [*folder.glob("*.log"), *folder.glob("*.lock")]:
        if leftover.stem not in keep:
            leftover.unlink(missing_ok=True)


def _start(idle_s: float) -> int:
    folder = client.server_dir()
    folder.mkdir(mode=0o700, parents=True, exist_ok=True)
    if not client._private(folder):
        print(f"error: {folder} must belong to you alone (mode 700) to hold a server's socket;"
              f" set {client.ENV_DIR} to another folder", file=sys.stderr)
        return 2
    key = client.fingerprint()
    with open(folder / f"{key}.lock", "w") as lock:  # two starts at once: one server
        fcntl.flock(lock, fcntl.LOCK_EX)
        _clean_up_after_dead_servers()
        if any(s["current"] and s["alive"] for s in _servers()):
            print(f"a warm server for this code is already running ({client.socket_path(key)})")
            return 0
        return _spawn(idle_s, key, lock.fileno())


def _spawn(idle_s: float, key: str, lock_fd: int) -> int:
    """Start the server in the background (a session of its own); return once it is ready."""
    log_path = client.server_dir() / f"{key}.log"
    ready_read, ready_write = os.pipe()  # "ok" once it accepts commands; closed if it fails
    pid = os.fork()
    if pid == 0:  # detach: a session of its own, no terminal, output to its log
        os.close(ready_read)
        os.close(lock_fd)  # the lock is the starter's; the server must not hold it
        os.setsid()
        if os.fork() != 0:
            os._exit(0)
        log = os.open(log_path, os.O_WRONLY | os.O_CREAT | os.O_TRUNC, 0o600)
        null = os.open(os.devnull, os.O_RDONLY)
        for target, fd in ((0, null), (1, log), (2, log)):
            os.dup2(fd, target)
        os.close(log)
        os.close(null)
        os.chdir("/")
        try:
            serve(idle_s, key, ready_write)
        except SystemExit:  # stopped
            pass
        except BaseException:  # noqa: BLE001  (into its log; the starter reports the failure)
            traceback.print_exc()
        finally:
            _flush()
            os._exit(0)
    os.close(ready_write)
    os.waitpid(pid, 0)
    with os.fdopen(ready_read, "rb") as ready:
        started = ready.read(2) == b"ok"
    if not started:
        print(f"error: the warm server did not start; see {log_path}", file=sys.stderr)
        return 1
    print(f"warm server ready: commands of this code now start warm "
          f"(idle exit after {idle_s / 60:g} min; python -m pipeline.server stop)")
    return 0


def _stop() -> int:
    pids = [info["pid"] for info in _servers() if info["alive"]]
    for pid in pids:
        _kill(pid, signal.SIGTERM)
    deadline = time.monotonic() + 10
    while any(_alive(pid) for pid in pids) and time.monotonic() < deadline:
        time.sleep(0.05)
    for pid in pids:  # one stuck in a long import or write
        if _alive(pid):
            _kill(pid, signal.SIGKILL)
    print(f"stopped {len(pids)} warm server{'s' if len(pids) != 1 else ''}")
    return 0


def _alive(pid: int) -> bool:
    """Whether process ``pid`` runs (a zombie, ended but not yet reaped, does not)."""
    try:
        os.kill(pid, 0)
    except OSError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _status() -> int:
    servers = [s for s in _servers() if s["alive"]]
    if not servers:
        print("no warm server running; python -m pipeline.server start")
        return 0
    for info in servers:
        state = "serves this code" if info["current"] else "serves other code"
        print(f"pid {info['pid']}: {state} ({info['root']}), started "
              f"{time.strftime('%H:%M:%S', time.localtime(info['started']))}, "
              f"idle exit after {info['idle_s'] / 60:g} min")
    return 0


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m pipeline.server",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("action", choices=("start", "stop", "status"))
    parser.add_argument("--idle-min", type=float, default=60.0,
                        help="exit after this many minutes without a command (default 60)")
    args = parser.parse_args(argv)
    if args.action == "start":
        if not args.idle_min > 0:
            parser.error(f"--idle-min must be > 0, got {args.idle_min:g}")
        return _start(60.0 * args.idle_min)
    return _stop() if args.action == "stop" else _status()


if __name__ == "__main__":
    # Run as pipeline.server, not as __main__: the commands it forks read its state there.
    from pipeline import server
    sys.exit(server.main())
