"""Benchmark of the model and the pipeline: whole processes, medians, ratios within one run.

    python benchmarks/bench.py [--repeats 5] [--routes] [--large] [--turn-only]
                               [--only PART ...] [--out outputs/bench.json]

Every figure is the median of ``--repeats`` whole processes; variants that are compared take
turns (round robin), so that a slow spell of a shared host falls on all of them, and ratios are
taken within one invocation. Measured:

- the 40 deg turn at R = 30 m as a whole process, logging on and off: wall time, its
  simulation loop's real-time factor, the share of logging;
- the cost of one physics step (loop wall / steps) and the same turn's loop at half the step;
- the whole study (``python -m pipeline``) with the basic launcher and with joblib on 2 workers;
- a 32-run sweep (eight radii at four speeds, 40 deg turns, logged) with the basic launcher
  and with joblib on 2 workers;
- with ``--routes``: the lawnmower route's loop real-time factor (basic and tracker drivers),
  and ``study=routes`` as one whole process;
- with ``--large``: 100- and 1000-run sweeps of short turns on 2 joblib workers (cost per run,
  the launching process's peak memory), and indexing and fitting the 1000-run sweep.
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent


def command(*overrides: str) -> list[str]:
    return [sys.executable, "-m", "pipeline", *overrides]


def timed(cmd: list[str], cwd: Path) -> dict:
    """Wall time, exit status and the peak memory (KiB) of the launching process."""
    start = time.perf_counter()
    proc = subprocess.run(["/usr/bin/time", "-f", "%M", *cmd], cwd=cwd, capture_output=True,
                          text=True)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        raise RuntimeError(f"{' '.join(cmd)} failed: {proc.stderr[-2000:]}")
    peak_kib = int(proc.stderr.strip().splitlines()[-1])
    return {"wall_s": wall, "peak_rss_mib": peak_kib / 1024.0, "stdout": proc.stdout}


def summary_of(folder: Path) -> dict:
    return json.loads((folder / "summary.json").read_text())


def rounds(variants: dict[str, callable], repeats: int) -> dict[str, list[dict]]:
    """Run every variant ``repeats`` times, taking turns."""
    results = {name: [] for name in variants}
    for _ in range(repeats):
        for name, run in variants.items():
            results[name].append(run())
    return results


def median(values) -> float:
    return float(statistics.median(values))


def bench_turn(work: Path, repeats: int) -> dict:
    counter = iter(range(10 ** 6))

    def turn(*extra):
        def run():
            out = work / f"turn{next(counter)}"
            result = timed(command("stage=simulate", f"hydra.run.dir={out}", *extra), work)
            s = summary_of(out)
            result.update(loop_s=s["wall_s"], sim_s=s["sim_time_s"], steps=s["steps"],
                          log_s=s["log_wall_s"])
            return result
        return run

    r = rounds({"logging on": turn(), "logging off": turn("log=off"),
                "half step": turn("log=off", "sim.dt_s=0.0008")}, repeats)
    on, off, half = r["logging on"], r["logging off"], r["half step"]
    return {
        "process_s": {"logging on": median([x["wall_s"] for x in on]),
                      "logging off": median([x["wall_s"] for x in off])},
        "loop_s": median([x["loop_s"] for x in off]),
        "loop_real_time_factor": median([x["sim_s"] / x["loop_s"] for x in off]),
        "process_real_time_factor": median([x["sim_s"] / x["wall_s"] for x in on]),
        "step_us": median([1e6 * x["loop_s"] / x["steps"] for x in off]),
        "half_step_loop_ratio": median([h["loop_s"] for h in half]) / median(
            [x["loop_s"] for x in off]),
        "log_write_s": median([x["log_s"] for x in on]),
        "logging_share_of_process": median([x["wall_s"] for x in on]) / median(
            [x["wall_s"] for x in off]) - 1.0,
        "peak_rss_mib": median([x["peak_rss_mib"] for x in on]),
    }


def bench_study(work: Path, repeats: int) -> dict:
    counter = iter(range(10 ** 6))

    def study(*extra):
        return lambda: timed(command(f"hydra.run.dir={work / f'study{next(counter)}'}", *extra),
                             work)

    r = rounds({"basic": study(), "joblib 2": study("hydra/launcher=joblib",
                                                    "hydra.launcher.n_jobs=2")}, repeats)
    basic, joblib = median([x["wall_s"] for x in r["basic"]]), median(
        [x["wall_s"] for x in r["joblib 2"]])
    return {"study_s": {"basic": basic, "joblib 2": joblib}, "joblib_speedup": basic / joblib}


SHORT = ("run.max_theta_deg=5", "run.theta_step_deg=2.5", "log=off", "sim.output_rate_hz=10")


def sweep(work: Path, name: str, radii: list[float], *extra) -> dict:
    folder = work / name
    values = ",".join(f"{r:g}" for r in radii)
    return timed(command("-m", "stage=simulate", *SHORT, f"run.radius_m={values}",
                         f"hydra.sweep.dir={folder}", *extra), work)


def bench_sweeps(work: Path, repeats: int) -> dict:
    """A design-study sweep: eight radii at four speeds, whole 40 deg turns, logged."""
    counter = iter(range(10 ** 6))

    def variant(*extra):
        def run():
            folder = work / f"sweep32_{next(counter)}"
            return timed(command("-m", "stage=simulate", "run.radius_m=range(30,70,5)",
                                 "run.speed_m_s=0.5,0.6,0.7,0.8", f"hydra.sweep.dir={folder}",
                                 *extra), work)
        return run

    r = rounds({"basic": variant(), "joblib 2": variant("hydra/launcher=joblib",
                                                        "hydra.launcher.n_jobs=2")}, repeats)
    basic, joblib = median([x["wall_s"] for x in r["basic"]]), median(
        [x["wall_s"] for x in r["joblib 2"]])
    return {"sweep32_s": {"basic": basic, "joblib 2": joblib}, "joblib_speedup": basic / joblib}


def bench_routes(work: Path, repeats: int) -> dict:
    """The lawnmower pattern (485 s of driving) as a whole process per driver, logging off:
    its loop's real-time factor; and ``study=routes`` once, as a user runs it."""
    counter = iter(range(10 ** 6))

    def route(driver):
        def run():
            out = work / f"route{next(counter)}"
            result = timed(command("stage=route", "route=lawnmower", f"drive.driver={driver}",
                                   "log=off", f"hydra.run.dir={out}"), work)
            s = summary_of(out)
            result.update(loop_s=s["wall_s"], sim_s=s["sim_time_s"])
            return result
        return run

    r = rounds({"basic": route("basic"), "tracker": route("tracker")}, repeats)
    out = {f"{name}_loop_real_time_factor": median([x["sim_s"] / x["loop_s"] for x in runs])
           for name, runs in r.items()}
    out.update({f"{name}_process_s": median([x["wall_s"] for x in runs])
                for name, runs in r.items()})
    out["study_routes_s"] = timed(command("study=routes",
                                          f"hydra.run.dir={work / 'routes_study'}"), work)["wall_s"]
    return out


def bench_large(work: Path) -> dict:
    out = {}
    for n in (100, 1000):
        radii = [30 + 0.01 * i for i in range(n)]
        result = sweep(work, f"sweep{n}", radii, "hydra/launcher=joblib",
                       "hydra.launcher.n_jobs=2")
        out[f"sweep{n}"] = {"wall_s": result["wall_s"], "per_run_s": result["wall_s"] / n,
                            "launcher_peak_rss_mib": result["peak_rss_mib"]}
    out["per_run_ratio_1000_to_100"] = out["sweep1000"]["per_run_s"] / out["sweep100"]["per_run_s"]
    folder = work / "sweep1000"
    index = timed(command("stage=index", f"index.source={folder}",
                          f"hydra.run.dir={work / 'index1000'}"), work)
    fit = timed(command("stage=fit", f"fit.source={folder}", "fit.min_radii=2",
                        f"hydra.run.dir={work / 'fit1000'}"), work)
    out["index_1000_s"], out["fit_1000_s"] = index["wall_s"], fit["wall_s"]
    return out


PARTS = ("turn", "sweeps", "study", "routes", "large")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--study-repeats", type=int, default=3)
    parser.add_argument("--large", action="store_true", help="100- and 1000-run sweeps too")
    parser.add_argument("--skip-study", action="store_true")
    parser.add_argument("--routes", action="store_true",
                        help="the lawnmower route per driver, and study=routes once")
    parser.add_argument("--turn-only", action="store_true",
                        help="only the turn (logging on and off, half step): a quick check")
    parser.add_argument("--only", action="append", choices=PARTS,
                        help="measure only this part (repeatable), e.g. to measure it again")
    parser.add_argument("--out", type=Path, default=ROOT / "outputs" / "bench.json")
    args = parser.parse_args()
    parts = args.only or (["turn"] if args.turn_only else
                          ["turn", "sweeps"] + ["study"] * (not args.skip_study)
                          + ["routes"] * args.routes + ["large"] * args.large)
    results = {"started": time.strftime("%Y-%m-%d %H:%M:%S"), "repeats": args.repeats}
    args.out.parent.mkdir(parents=True, exist_ok=True)

    def record(name: str, value: dict) -> None:  # each part kept as soon as it is measured
        results[name] = value
        print(json.dumps({name: value}, indent=2), flush=True)
        args.out.write_text(json.dumps(results, indent=2) + "\n")

    with tempfile.TemporaryDirectory(prefix="frtv-bench-") as tmp:
        work = Path(tmp)
        measure = {"turn": lambda: bench_turn(work, args.repeats),
                   "sweeps": lambda: bench_sweeps(work, max(1, args.repeats // 2)),
                   "study": lambda: bench_study(work, args.study_repeats),
                   "routes": lambda: bench_routes(work, max(1, args.repeats // 2)),
                   "large": lambda: bench_large(work)}
        for part in PARTS:
            if part in parts:
                record(part, measure[part]())
    print(f"-> {args.out}")


if __name__ == "__main__":
    main()
