"""Benchmark: whole runs timed as a user runs them.

``python -m pipeline.bench [--repeats N] [--out FILE]`` runs the 40 deg turn at R = 30 m as
whole processes (``python -m pipeline stage=simulate ...``) several times and prints medians:
the process wall time, the simulation loop's wall time from summary.json, and the real-time
factor (simulated s / loop wall s). Figures are written to a JSON file as well.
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

TURN = ["stage=simulate", "steering=basic", "run.radius_m=30", "run.speed_m_s=0.7",
        "run.max_heading_deg=40"]


def time_process(overrides: list[str], out_dir: Path) -> dict:
    """Run one whole process; return its wall time and its summary's timings."""
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline", *overrides, f"hydra.run.dir={out_dir}"],
                   check=True, capture_output=True, text=True)
    process_s = time.perf_counter() - start
    summary = json.loads((out_dir / "summary.json").read_text())
    return {"process_s": process_s, "loop_s": summary["wall_s"],
            "sim_time_s": summary["sim_time_s"]}


def bench_turn(repeats: int, extra: list[str] | None = None) -> dict:
    """Median timings of the benchmark turn over ``repeats`` whole processes."""
    runs = []
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            runs.append(time_process(TURN + list(extra or []), Path(tmp) / f"run{k}"))
    loop_s = statistics.median(r["loop_s"] for r in runs)
    process_s = statistics.median(r["process_s"] for r in runs)
    sim_s = runs[0]["sim_time_s"]
    return {"repeats": repeats, "sim_time_s": sim_s, "median_loop_wall_s": loop_s,
            "median_process_wall_s": process_s, "real_time_factor_loop": sim_s / loop_s,
            "real_time_factor_process": sim_s / process_s}


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--out", type=Path, default=Path("outputs/bench.json"))
    args = parser.parse_args(argv)
    result = {"turn_r30_40deg": bench_turn(args.repeats)}
    t = result["turn_r30_40deg"]
    print(f"40 deg turn at R = 30 m ({t['sim_time_s']:.1f} s simulated), median of {args.repeats}:")
    print(f"  simulation loop  {t['median_loop_wall_s']:.3f} s wall  -> {t['real_time_factor_loop']:.1f}x real time")
    print(f"  whole process    {t['median_process_wall_s']:.3f} s wall  -> {t['real_time_factor_process']:.1f}x real time")
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")
    print(f"written to {args.out}")
    return result


if __name__ == "__main__":
    main()
