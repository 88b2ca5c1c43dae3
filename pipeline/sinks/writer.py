"""Writing a run's log files and then its summary, here or in a helper process.

Importing the Rerun SDK and the MCAP libraries takes about 0.3 s, and writing a run's two logs
about 45 ms: as long as a whole turn's simulation. A command that will simulate starts a helper
process at once (``start``). It imports the sinks on the other core while this process starts
up and simulates; each finished run is handed to it (``finish``) and this process goes on to
the next job while the helper writes the logs and, last, summary.json. ``drain`` waits until
every run handed over is whole (the entry point calls it before exiting, the sweep index before
indexing). Without a helper, or if it dies, the same is done here. Files are written under
temporary names and renamed when whole, whichever process writes them.

The helper is forked when no simulation has run in this process yet (the entry point starts it
before any): it then inherits pandas and the rest already imported and is ready in a fraction
of the time a fresh interpreter takes, which mattered: a spawned helper was still importing
when a single turn had finished, and made logging cost 12-13 % of its wall time.
"""

from __future__ import annotations

import multiprocessing
import sys
import time
from pathlib import Path

from frtv_dart.record import STATUS_FAILED, RunRecord
from pipeline import runs
from pipeline.files import atomic_path, write_json


def write_logs(record: RunRecord, out_dir: Path, log) -> dict[str, str]:
    """Write the enabled log files of a run into ``out_dir``; return {kind: file name}."""
    files = {}
    if log.mcap:
        from pipeline.sinks.mcap_sink import write_mcap
        with atomic_path(out_dir / runs.MCAP_FILE) as tmp, open(tmp, "wb") as stream:
            write_mcap(record, stream, rate_hz=log.rate_hz)
        files["mcap"] = runs.MCAP_FILE
    if log.rerun:
        from pipeline.sinks.rerun_sink import write_rrd
        with atomic_path(out_dir / runs.RRD_FILE) as tmp:
            write_rrd(record, tmp, rate_hz=log.rate_hz, recording_name=out_dir.name)
        files["rerun"] = runs.RRD_FILE
    return files


def _warm_up() -> None:
    """Write the logs of a two-row run once, to pay the sinks' first-call costs up front."""
    import tempfile
    from dataclasses import asdict

    import pandas as pd

    from frtv_dart.metrics import SAMPLE_COLUMNS
    from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
    from frtv_dart.record import TRAJECTORY_COLUMNS
    from pipeline.config import LogConfig

    trajectory = pd.DataFrame(0.0, index=range(2), columns=TRAJECTORY_COLUMNS)
    trajectory["t_s"] = [0.0, 0.05]
    trajectory["qw"] = 1.0
    config = {"vehicle": asdict(VehicleParams()), "ground": asdict(GroundParams()),
              "sim": asdict(SimParams()), "run": asdict(RunParams()),
              "steering": {"law": "basic"}}
    record = RunRecord(config=config, status="completed", reason="", sim_time_s=0.05,
                       wall_s=0.0, steps=10, trajectory=trajectory,
                       samples=pd.DataFrame([[0.0] * len(SAMPLE_COLUMNS)], columns=SAMPLE_COLUMNS))
    with tempfile.TemporaryDirectory() as tmp:
        write_logs(record, Path(tmp), LogConfig())


def finish_here(record: RunRecord, out_dir: Path, log, files: dict[str, str]) -> None:
    """Write a run's logs (unless it failed) and then its summary.json, in this process."""
    files = dict(files)
    start = time.perf_counter()
    if record.status != STATUS_FAILED:
        files.update(write_logs(record, out_dir, log))
    write_json(out_dir / runs.SUMMARY_FILE, runs.summary_of(record, files, time.perf_counter() - start))


def _serve(conn, parent_end=None) -> None:
    """The helper process: import the sinks and warm them up, then finish runs until told to
    stop, acknowledging each. ``parent_end``: this process's inherited copy of the other end
    of the pipe, closed so that the pipe ends when the command does."""
    if parent_end is not None:
        parent_end.close()
    try:
        _warm_up()
    except Exception:  # a warm-up is an optimisation; real writes report their own errors
        pass
    while True:
        try:
            message = conn.recv()
        except EOFError:
            return
        if message is None:
            return
        try:
            finish_here(*message)
            conn.send(None)
        except Exception as exc:  # report it; the caller writes the run itself
            conn.send(f"{type(exc).__name__}: {exc}")


class _Helper:
    def __init__(self) -> None:
        # Forked while no simulation has run here: before DART is loaded, or in a command the
        # warm server forked (DART imported, no world built yet, as in the server itself).
        from pipeline import server
        forked = "dartpy" not in sys.modules or server.serving()
        context = multiprocessing.get_context("fork" if forked else "spawn")
        self._conn, child = context.Pipe()
        self._process = context.Process(target=_serve, daemon=True, name="frtv-log-writer",
                                        args=(child, self._conn) if forked else (child,))
        self._process.start()
        child.close()
        self.pending: list[tuple] = []

    def submit(self, job: tuple) -> None:
        self._conn.send(job)
        self.pending.append(job)

    def wait_one(self) -> None:
        """Wait for the oldest run handed over (raises if the helper failed or died)."""
        while not self._conn.poll(0.2):
            if not self._process.is_alive():
                raise RuntimeError("the log writer process died")
        error = self._conn.recv()
        self.pending.pop(0)
        if error is not None:
            raise RuntimeError(error)


_helper: _Helper | None = None


def start() -> None:
    """Start the helper process now, so that its imports overlap this process's work."""
    global _helper
    if _helper is None:
        _helper = _Helper()


def finish(record: RunRecord, out_dir: Path, log, files: dict[str, str]) -> None:
    """Write a run's logs and summary: handed to the helper when there is one, else here."""
    if _helper is None:
        finish_here(record, out_dir, log, files)
        return
    try:
        _helper.submit((record, out_dir, log, files))
    except (OSError, EOFError, ValueError):
        _give_up()
        finish_here(record, out_dir, log, files)


def drain() -> None:
    """Return once every run handed to the helper is whole on disk."""
    while _helper is not None and _helper.pending:
        try:
            _helper.wait_one()
        except (RuntimeError, OSError, EOFError):
            job = _helper.pending.pop(0)
            finish_here(*job)  # this one failed in the helper: write it here


def _give_up() -> None:
    """Stop using the helper: finish what it still holds here, then forget it."""
    global _helper
    helper, _helper = _helper, None
    for job in helper.pending if helper else []:
        finish_here(*job)
