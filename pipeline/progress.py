"""Progress of sweeps, whatever launcher runs them, and the jobs' watch on their launcher.

A sweep keeps a ``.progress`` folder in its sweep directory: ``start.json`` (jobs, start time,
the launching process) and one ``<job>.done`` file per finished job holding its result line.
Every job, in this process or in a launcher's worker, counts the ``.done`` files after writing
its own, so its line reads ``[done/total]`` correctly however many run at once; tqdm formats
the counts with the elapsed time, the rate and the time left. In the launching process a tqdm
bar follows the same files while the sweep runs (on a terminal only; logs get the lines).
"""

from __future__ import annotations

import json
import logging
import os
import signal
import socket
import threading
import time
from pathlib import Path

from tqdm import tqdm

log = logging.getLogger("frtv")

PROGRESS_DIR = ".progress"
START_FILE = "start.json"
BAR_FORMAT = "{n_fmt}/{total_fmt} {elapsed}<{remaining}, {rate_fmt}"


class SweepProgress:
    """The launching side: start the progress folder, show a bar while the sweep runs."""

    def __init__(self, sweep_dir: Path, total: int, label: str) -> None:
        self.folder = Path(sweep_dir) / PROGRESS_DIR
        self.total, self.label = total, label
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None

    def __enter__(self) -> "SweepProgress":
        self.folder.mkdir(parents=True, exist_ok=True)
        for old in self.folder.glob("*.done"):
            old.unlink(missing_ok=True)
        start = {"total": self.total, "started_unix_s": time.time(), "launcher_pid": os.getpid(),
                 "launcher_host": host_id()}
        (self.folder / START_FILE).write_text(json.dumps(start))
        self._thread = threading.Thread(target=self._follow, name="frtv-progress", daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=2.0)

    def done(self) -> int:
        return sum(1 for _ in self.folder.glob("*.done"))

    def _follow(self) -> None:
        # disable=None: no bar unless stderr is a terminal.
        with tqdm(total=self.total, desc=self.label, unit="run", disable=None, leave=False,
                  dynamic_ncols=True) as bar:
            while not self._stop.wait(0.25):
                bar.update(self.done() - bar.n)


def job_line(sweep_dir: Path | None, job_index: int | None, line: str) -> str:
    """Mark this job done in its sweep and return its line with the sweep's progress in front
    (the line alone outside a sweep)."""
    if sweep_dir is None or job_index is None:
        return line
    folder = Path(sweep_dir) / PROGRESS_DIR
    try:
        start = json.loads((folder / START_FILE).read_text())
        (folder / f"{job_index}.done").write_text(line + "\n")
        done = sum(1 for _ in folder.glob("*.done"))
    except (OSError, ValueError):  # no progress folder (a sweep started by hand): no count
        return line
    meter = tqdm.format_meter(done, start["total"], time.time() - start["started_unix_s"],
                              bar_format=BAR_FORMAT, unit="run")
    return f"[{meter}] {line}"


def host_id() -> str:
    """This machine, as far as a process id means anything: the host name and this boot."""
    try:
        boot = Path("/proc/sys/kernel/random/boot_id").read_text().strip()
    except OSError:
        boot = ""
    return f"{socket.gethostname()}/{boot}"


def launcher_pid(sweep_dir: Path | None) -> int | None:
    """The process that launched this job's sweep, if it recorded itself on this machine (a
    cluster launcher's worker on another host cannot watch it by its process id)."""
    if sweep_dir is None:
        return None
    try:
        start = json.loads((Path(sweep_dir) / PROGRESS_DIR / START_FILE).read_text())
        return int(start["launcher_pid"]) if start.get("launcher_host") == host_id() else None
    except (OSError, ValueError, KeyError, TypeError, AttributeError):
        return None


_WATCHED: set[int] = set()


def stop_with_launcher(pid: int | None, every_s: float = 0.5) -> None:
    """In a launcher's worker process: end this process (SIGTERM) soon after the launching
    process ``pid`` is gone, even if it was killed with SIGKILL, so that no worker goes on
    writing runs for a sweep nobody waits for. Once per process and launcher; no-op for the
    launching process itself."""
    if pid is None or pid == os.getpid() or pid in _WATCHED or not _is_ancestor(pid):
        return  # a pid read from the sweep folder that did not start this process: not ours
    _WATCHED.add(pid)

    def watch() -> None:
        while _alive(pid):
            time.sleep(every_s)
        log.warning(f"the launching process {pid} is gone: stopping this worker")
        os.kill(os.getpid(), signal.SIGTERM)

    threading.Thread(target=watch, name="frtv-launcher-watch", daemon=True).start()


def _is_ancestor(pid: int) -> bool:
    """Whether ``pid`` started this process, directly or through its children."""
    current = os.getpid()
    for _ in range(64):
        try:
            parent = int(Path(f"/proc/{current}/stat").read_text().rsplit(")", 1)[1].split()[1])
        except (OSError, IndexError, ValueError):
            return os.getppid() == pid  # no /proc: the parent alone
        if parent == pid:
            return True
        if parent <= 1:
            return False
        current = parent
    return False


def _alive(pid: int) -> bool:
    """Whether ``pid`` runs; a zombie (ended, not yet reaped) does not."""
    if not Path("/proc").is_dir():  # not Linux: no zombie check
        try:
            os.kill(pid, 0)
        except ProcessLookupError:
            return False
        return True
    try:
        state = Path(f"/proc/{pid}/stat").read_text().rsplit(")", 1)[1].split()[0]
    except (OSError, IndexError):
        return False
    return state != "Z"


class _Every:
    """True once every ``every_s`` seconds of wall time, counted from the first call (when the
    loop starts driving, not while the model is built and its kernel compiled)."""

    def __init__(self, every_s: float) -> None:
        self.every_s = every_s
        self._next: float | None = None

    def due(self) -> bool:
        now = time.perf_counter()
        if self._next is None:
            self._next = now + self.every_s
        elif now >= self._next:
            self._next = now + self.every_s
            return True
        return False


class RunProgress(_Every):
    """During a long run, a line every ``every_s`` seconds of wall time with the angle reached."""

    def __init__(self, label: str, target_deg: float, every_s: float = 5.0) -> None:
        super().__init__(every_s)
        self.label, self.target_deg = label, target_deg

    def __call__(self, theta_deg: float, sim_time_s: float) -> None:
        if self.due():
            log.info(f"  {self.label}: theta {theta_deg:.1f} of {self.target_deg:g} deg at "
                     f"t = {sim_time_s:.1f} s")


class RouteProgress(_Every):
    """During a long route run, a line every ``every_s`` seconds of wall time with the segment
    being driven (reads the route task's state)."""

    def __init__(self, label: str, task, every_s: float = 5.0) -> None:
        super().__init__(every_s)
        self.label, self.task = label, task

    def __call__(self, _theta: float, sim_time_s: float) -> None:
        if self.due():
            log.info(f"  {self.label}: segment {self.task.current + 1} of "
                     f"{len(self.task.planned)} at t = {sim_time_s:.1f} s")
