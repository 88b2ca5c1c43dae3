"""Benchmark of the model and the pipeline, as a user runs them.

``python -m pipeline.bench [--repeats N] [--study-repeats M] [--skip-study] [--out FILE]``

Prints, for this machine, and writes to a JSON file (default ``outputs/bench.json``) so that
two versions can be compared:

- real-time factor of a 40 deg turn at R = 30 m, logging off and on (whole processes);
- the split of one physics step's cost (DART's step, the contact force element, the steering
  law, state read-out, per-step recording, logging), in microseconds per step, and the bare DART
  step of the same bodies with no contact forces and no Python work between steps;
- peak memory of one run;
- how wall time grows with simulated time (10, 20, 40 deg) and with contact points per row;
- the same turn simulated alone and two at once: the most 2 workers can gain on this machine;
- the whole study (``python -m pipeline``) with the default launcher and on 2 workers (joblib
  and the fork-pool launcher), sweeps of 8, 32 and 64 runs on 1 and 2 workers, and what a
  sweep command costs besides its runs;
- the turn, the study and the sweeps again with the commands handed to a warm server
  (``pipeline.server``, started by the benchmark in a folder of its own); every other command
  runs cold, whatever server the user has running.

Every whole-run figure is the median of several whole processes; ratios are taken between
figures measured in the same invocation.
"""

from __future__ import annotations

import argparse
import contextlib
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

TURN = ["stage=simulate", "steering=basic", "run.radius_m=30", "run.speed_m_s=0.7",
        "run.max_heading_deg=40"]


COLD = dict(os.environ, FRTV_SERVER="off")  # the environment of the cold commands


@contextlib.contextmanager
def warm_server():
    """A warm server of the benchmark's own; yields the environment of commands served by it."""
    with tempfile.TemporaryDirectory(prefix="frtv-bench-srv-") as folder:
        env = dict(os.environ, FRTV_SERVER_DIR=folder)
        env.pop("FRTV_SERVER", None)
        server = [sys.executable, "-m", "pipeline.server"]
        subprocess.run(server + ["start", "--idle-min", "60"], env=env, check=True,
                       stdout=subprocess.DEVNULL)
        try:
            yield env
        finally:
            subprocess.run(server + ["stop"], env=env, check=True, stdout=subprocess.DEVNULL)


def _pipeline(overrides: list[str], env: dict | None = None) -> float:
    return _pipeline_with_cpu(overrides, env)[0]


def _children_cpu_s() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _pipeline_with_cpu(overrides: list[str], env: dict | None = None) -> tuple[float, float]:
    """Wall time of one whole command, and the CPU time (user + system) of all its processes
    (of a served command: only its caller's; the command runs under the server)."""
    cpu = _children_cpu_s()
    start = time.perf_counter()
    subprocess.run([sys.executable, "-m", "pipeline", *overrides], check=True,
                   stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True,
                   env=COLD if env is None else env)
    return time.perf_counter() - start, _children_cpu_s() - cpu


def time_turns(variants: dict[str, list[str]], repeats: int,
               envs: dict[str, dict] | None = None) -> dict[str, dict]:
    """Median timings of the benchmark turn with each variant's overrides, over ``repeats``
    whole processes each (in ``envs[name]``, else cold); the variants take turns (a slow spell
    then falls on all of them)."""
    envs = envs or {}
    samples: dict[str, dict[str, list]] = {
        name: {"process": [], "loop": [], "log": [], "summary": []} for name in variants}
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(repeats):
            for name, extra in variants.items():
                out = Path(tmp) / f"{name}_{k}"
                got = samples[name]
                got["process"].append(_pipeline(TURN + extra + [f"hydra.run.dir={out}"],
                                                 envs.get(name)))
                summary = json.loads((out / "summary.json").read_text())
                got["loop"].append(summary["wall_s"])
                got["log"].append(summary["log_wall_s"])
                got["summary"] = summary
    results = {}
    for name, got in samples.items():
        summary = got["summary"]
        sim_s = summary["sim_time_s"]
        result = {"sim_time_s": sim_s, "steps": summary["steps"],
                  "process_wall_s": statistics.median(got["process"]),
                  "loop_wall_s": statistics.median(got["loop"]),
                  "log_wall_s": statistics.median(got["log"])}
        result["real_time_factor_loop"] = sim_s / result["loop_wall_s"]
        result["real_time_factor_process"] = sim_s / result["process_wall_s"]
        result["step_us"] = 1e6 * result["loop_wall_s"] / summary["steps"]
        results[name] = result
    return results


def peak_memory_mb() -> float:
    """Peak resident memory of one whole run (logging on), in MB."""
    code = ("import resource, runpy, sys\n"
            "sys.argv = ['pipeline'] + sys.argv[1:]\n"
            "try:\n    runpy.run_module('pipeline', run_name='__main__')\n"
            "except SystemExit:\n    pass\n"
            "print('MAXRSS', resource.getrusage(resource.RUSAGE_SELF).ru_maxrss)")
    with tempfile.TemporaryDirectory() as tmp:
        out = subprocess.run([sys.executable, "-c", code, *TURN, f"hydra.run.dir={tmp}/run"],
                             check=True, capture_output=True, text=True)
    line = [ln for ln in out.stdout.splitlines() if ln.startswith("MAXRSS")][-1]
    return int(line.split()[1]) / 1024.0  # ru_maxrss is in kB on Linux


def _per_call_us(fn, n: int) -> float:
    start = time.perf_counter()
    for _ in range(n):
        fn()
    return 1e6 * (time.perf_counter() - start) / n


def step_split(n: int = 4000) -> dict:
    """Microseconds per step of each part of the loop, each timed alone on a settled vehicle."""
    from frtv_dart.contact import TrackContact
    from frtv_dart.forces import VehicleForces
    from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
    from frtv_dart.simulate import _Recorder
    from frtv_dart.steering import BasicSteering
    from frtv_dart.vehicle import build_model, place

    vehicle, ground, sim, run = VehicleParams(), GroundParams(), SimParams(), RunParams()
    model = build_model(vehicle, ground, sim.dt_s)
    place(model, 0.0)
    skeleton, world = model.skeleton, model.world
    forces = VehicleForces(TrackContact(vehicle, ground), vehicle.sprocket_radius_m,
                           model.buoyancy_force_n, float(model.buoyancy_centre_body_m[2]))
    law = BasicSteering(vehicle, run)
    q, dq = skeleton.getPositions(), skeleton.getVelocities()
    omega = law.sprocket_speeds_rad_s(3.0, 10.0)
    forces.update(q, dq, omega)  # compile or load the kernel first
    bodies = [j.getChildBodyNode() for j in model.sprockets]
    recorder = _Recorder(skeleton.getNumDofs(), 4, capacity=n + 1)

    def apply():
        for body, torque in zip(bodies, forces.torques):
            body.setExtTorque(torque)
        skeleton.setCommands(forces.commands)

    def dart_step():
        skeleton.setCommands(forces.commands)
        world.step()
        skeleton.getJointConstraintImpulses()

    parts = {
        "dart_step": _per_call_us(dart_step, n),
        "force_element": _per_call_us(lambda: forces.update(q, dq, omega), n),
        "apply_forces": _per_call_us(apply, n),
        "steering_law": _per_call_us(lambda: law.sprocket_speeds_rad_s(3.0, 10.0), n),
        "state_readout": _per_call_us(lambda: (skeleton.getPositions(), skeleton.getVelocities()), n),
        "recording": _per_call_us(lambda: recorder.add(1.0, q, dq, omega, omega, 1.0), n),
    }
    bare_model = build_model(vehicle, ground, sim.dt_s)  # same bodies, nothing between steps
    place(bare_model, 0.0)
    parts_bare = _per_call_us(bare_model.world.step, n)
    return {"parts_us": parts, "bare_dart_step_us": parts_bare}


def _simulate_turns(n: int) -> float:
    """Median loop wall time of ``n`` benchmark turns simulated one after another (no files)."""
    from frtv_dart.params import GroundParams, RunParams, SimParams, VehicleParams
    from frtv_dart.simulate import simulate
    from frtv_dart.steering import BasicSteering

    vehicle, ground, sim, run = VehicleParams(), GroundParams(), SimParams(), RunParams()
    return statistics.median(simulate(vehicle, ground, sim, run, BasicSteering(vehicle, run)).wall_s
                             for _ in range(n))


def parallel_ceiling(repeats: int, turns: int = 4) -> dict:
    """The benchmark turn simulated in one process, and in two processes at once.

    Two workers can be at most 2 x (alone / two at once) faster than one, whatever the
    launcher: this machine's own limit, against which a sweep's speed-up is to be read.
    """
    import multiprocessing

    _simulate_turns(1)  # load the kernel before forking
    context = multiprocessing.get_context("fork")
    alone, together = [], []
    for _ in range(repeats):
        with context.Pool(1) as pool:
            alone += pool.map(_simulate_turns, [turns])
        with context.Pool(2) as pool:
            together += pool.map(_simulate_turns, [turns, turns])
    result = {"alone_s": statistics.median(alone), "two_at_once_s": statistics.median(together)}
    result["max_speedup_2_workers"] = 2 * result["alone_s"] / result["two_at_once_s"]
    return result


def scaling(repeats: int) -> dict:
    """Loop wall time against simulated time and against contact points per row."""
    turns = time_turns({str(angle): ["log=off", f"run.max_heading_deg={angle}"]
                        for angle in (10, 20, 40)}, repeats)
    by_angle = {angle: {"sim_time_s": t["sim_time_s"], "loop_wall_s": t["loop_wall_s"]}
                for angle, t in turns.items()}
    sims = np.array([v["sim_time_s"] for v in by_angle.values()])
    walls = np.array([v["loop_wall_s"] for v in by_angle.values()])
    slope, intercept = np.polyfit(sims, walls, 1)
    fitted = slope * sims + intercept
    r2 = 1 - np.sum((walls - fitted) ** 2) / np.sum((walls - walls.mean()) ** 2)
    turns = time_turns({str(points): ["log=off", f"ground.points_along={points}"]
                        for points in (8, 16, 32)}, repeats)
    by_points = {points: {"loop_wall_s": t["loop_wall_s"], "step_us": t["step_us"]}
                 for points, t in turns.items()}
    return {"by_max_heading_deg": by_angle, "wall_per_sim_s": slope, "linear_r2": r2,
            "by_points_along": by_points,
            "points_32_over_8": by_points["32"]["loop_wall_s"] / by_points["8"]["loop_wall_s"]}


LAUNCHERS = {"default": [],
             "forkpool_1": ["hydra/launcher=forkpool", "hydra.launcher.n_jobs=1"],
             "forkpool_2": ["hydra/launcher=forkpool", "hydra.launcher.n_jobs=2"],
             "joblib_2": ["hydra/launcher=joblib", "hydra.launcher.n_jobs=2"]}
SWEEPS = {
    # The source's radii at two speeds.
    "sweep8": ["-m", "stage=simulate", "run.radius_m=30,40,50,60", "run.speed_m_s=0.5,0.7"],
    # A design-study sweep: eight radii at four speeds.
    "sweep32": ["-m", "stage=simulate", "run.radius_m=range(30,70,5)",
                "run.speed_m_s=0.5,0.6,0.7,0.8"],
    # A larger design sweep: eight radii from 30 to 100 m at eight speeds, 0.4 to 1.1 m/s.
    "sweep64": ["-m", "stage=simulate", "run.radius_m=range(30,110,10)",
                "run.speed_m_s=range(0.4,1.2,0.1)"],
    # One 1 deg turn: what a sweep command costs besides its runs (start-up, index, exit).
    "sweep1_tiny": ["-m", "stage=simulate", "run.max_heading_deg=1", "run.theta_step_deg=1"],
}


def time_commands(commands: dict[str, list[str]], repeats: int, tmp: str, each_round=None,
                  envs: dict[str, dict] | None = None) -> dict[str, tuple[float, float]]:
    """Median wall time and CPU time of each command (in ``envs[name]``, else cold); the
    commands take turns, so that a slow spell of the machine falls on all of them rather than
    on one. ``each_round`` is called after every round (to sample the machine itself at the
    same times)."""
    envs = envs or {}
    walls: dict[str, list[float]] = {name: [] for name in commands}
    cpus: dict[str, list[float]] = {name: [] for name in commands}
    for k in range(repeats):
        for name, overrides in commands.items():
            key = "hydra.sweep.dir" if "-m" in overrides else "hydra.run.dir"
            wall, cpu = _pipeline_with_cpu(overrides + [f"{key}={tmp}/{name}_{k}"],
                                           envs.get(name))
            walls[name].append(wall)
            cpus[name].append(cpu)
        if each_round is not None:
            each_round()
    return {name: (statistics.median(walls[name]), statistics.median(cpus[name]))
            for name in commands}


def time_study(repeats: int, served: dict) -> dict:
    """The whole study (python -m pipeline) and sweeps of 8, 32 and 64 runs, on one worker and
    on two, cold and handed to the warm server (commands in the environment ``served``);
    ratios are between figures of this invocation."""
    commands: dict[str, list[str]] = {}
    envs: dict[str, dict] = {}
    for label, overrides in {"study": [], **SWEEPS}.items():
        if label == "study":
            names = ["default", "joblib_2", "forkpool_2", "served_default", "served_forkpool_2"]
        elif label == "sweep1_tiny":
            names = ["default", "forkpool_2", "served_forkpool_2"]
        else:
            names = ["default", "forkpool_1", "forkpool_2", "served_forkpool_1",
                     "served_forkpool_2"]
        for name in names:
            commands[f"{label}_{name}"] = overrides + LAUNCHERS[name.removeprefix("served_")]
            if name.startswith("served_"):
                envs[f"{label}_{name}"] = served
    commands["sweep8_logoff_default"] = SWEEPS["sweep8"] + ["log=off"]
    ceilings: list[float] = []
    with tempfile.TemporaryDirectory() as tmp:
        timed = time_commands(commands, repeats, tmp, envs=envs, each_round=lambda: ceilings.append(
            parallel_ceiling(1)["max_speedup_2_workers"]))
    out = {f"{name}_s": wall for name, (wall, _) in timed.items()}
    out["max_speedup_2_workers_between_rounds"] = statistics.median(ceilings)
    out.update({f"{name}_cpu_s": cpu for name, (_, cpu) in timed.items() if name not in envs})
    for launcher in ("joblib_2", "forkpool_2", "served_default", "served_forkpool_2"):
        for label in ("study", "sweep8", "sweep32", "sweep64"):
            if f"{label}_{launcher}_s" in out:
                out[f"{label}_speedup_{launcher}"] = (out[f"{label}_default_s"]
                                                      / out[f"{label}_{launcher}_s"])
    for label in ("sweep8", "sweep32", "sweep64"):  # the same launcher on one worker and on two
        for prefix in ("", "served_"):
            out[f"{label}_speedup_{prefix}forkpool_1_to_2"] = (
                out[f"{label}_{prefix}forkpool_1_s"] / out[f"{label}_{prefix}forkpool_2_s"])
        # What bounds it cold: the CPU the second worker adds, and the cores kept busy.
        out[f"{label}_cpu_forkpool_2_over_1"] = (out[f"{label}_forkpool_2_cpu_s"]
                                                 / out[f"{label}_forkpool_1_cpu_s"])
        out[f"{label}_cores_busy_forkpool_2"] = (out[f"{label}_forkpool_2_cpu_s"]
                                                 / out[f"{label}_forkpool_2_s"])
    out["sweep8_logging_share"] = out["sweep8_default_s"] / out["sweep8_logoff_default_s"] - 1
    return out


def main(argv: list[str] | None = None) -> dict:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=5, help="whole runs per turn figure")
    parser.add_argument("--study-repeats", type=int, default=3,
                        help="whole studies and sweeps per figure")
    parser.add_argument("--skip-study", action="store_true",
                        help="leave out the study and sweep timings (about 17 min)")
    parser.add_argument("--out", type=Path, default=Path("outputs/bench.json"))
    args = parser.parse_args(argv)

    result = {"machine": {"python": platform.python_version(), "cpus": os.cpu_count()}}
    result["peak_memory_mb"] = peak_memory_mb()
    with warm_server() as served:
        turns = time_turns({"off": ["log=off"], "on": [], "on_served": []}, args.repeats,
                           envs={"on_served": served})
        if not args.skip_study:
            result["study"] = time_study(args.study_repeats, served)
    off, on, on_served = turns["off"], turns["on"], turns["on_served"]
    result["turn_r30_40deg"] = {"logging_off": off, "logging_on": on, "logging_on_served": on_served,
                                "logging_share_of_process": on["process_wall_s"] / off["process_wall_s"] - 1,
                                "logging_share_of_loop": on["log_wall_s"] / on["loop_wall_s"]}
    split = step_split()
    split["whole_step_us"] = off["step_us"]
    split["whole_over_bare"] = off["step_us"] / split["bare_dart_step_us"]
    split["parts_us"]["logging"] = 1e6 * on["log_wall_s"] / on["steps"]
    result["step"] = split
    result["scaling"] = scaling(args.repeats)
    result["parallel_ceiling"] = parallel_ceiling(args.repeats)

    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(result, indent=2) + "\n")  # before printing: kept whatever
    t = result["turn_r30_40deg"]
    print(f"40 deg turn at R = 30 m ({off['sim_time_s']:.1f} s simulated, {off['steps']} steps), "
          f"median of {args.repeats} whole runs:")
    for label, r in (("logging off", off), ("logging on ", on), ("logging on, warm server", on_served)):
        print(f"  {label}: loop {r['loop_wall_s']:.3f} s -> {r['real_time_factor_loop']:.0f}x real "
              f"time; process {r['process_wall_s']:.2f} s -> {r['real_time_factor_process']:.1f}x")
    print(f"  logging adds {100 * t['logging_share_of_process']:.1f} % to the process wall time "
          f"(writing takes {1000 * on['log_wall_s']:.0f} ms, {100 * t['logging_share_of_loop']:.1f} % "
          "of the loop, in the log-writer process)")
    print("one step, us (each part timed alone): " + ", ".join(
        f"{k} {v:.1f}" for k, v in split["parts_us"].items()))
    print(f"  whole step {split['whole_step_us']:.1f} us = {split['whole_over_bare']:.2f} x the bare "
          f"DART step ({split['bare_dart_step_us']:.1f} us)")
    print(f"peak memory of one run: {result['peak_memory_mb']:.0f} MB")
    sc = result["scaling"]
    print("wall vs simulated time: " + ", ".join(
        f"{k} deg {v['sim_time_s']:.1f} s -> {v['loop_wall_s']:.3f} s" for k, v in sc["by_max_heading_deg"].items())
        + f" (linear R^2 {sc['linear_r2']:.4f})")
    print("contact points per row: " + ", ".join(
        f"{k}: {v['loop_wall_s']:.3f} s" for k, v in sc["by_points_along"].items())
        + f" (32/8 = {sc['points_32_over_8']:.2f} x)")
    pc = result["parallel_ceiling"]
    print(f"one turn's loop alone {pc['alone_s']:.3f} s, two at once {pc['two_at_once_s']:.3f} s each: "
          f"2 workers can be at most {pc['max_speedup_2_workers']:.2f} x faster than 1 here")
    if "study" in result:
        s = result["study"]
        print(f"median of {args.study_repeats} whole commands, taking turns:")
        for label, what in (("study", "whole study"), ("sweep8", "8-run sweep"),
                            ("sweep32", "32-run sweep"), ("sweep64", "64-run sweep")):
            joblib = (f"joblib {s[f'{label}_joblib_2_s']:.1f} s ({s[f'{label}_speedup_joblib_2']:.2f} x), "
                      if f"{label}_joblib_2_s" in s else "")
            print(f"  {what}: default launcher {s[f'{label}_default_s']:.1f} s; 2 workers: {joblib}"
                  f"forkpool {s[f'{label}_forkpool_2_s']:.1f} s ({s[f'{label}_speedup_forkpool_2']:.2f} x)")
            served = (f"default launcher {s[f'{label}_served_default_s']:.1f} s, "
                      if label == "study" else
                      f"forkpool on 1 worker {s[f'{label}_served_forkpool_1_s']:.1f} s, ")
            print(f"    warm server: {served}forkpool on 2 workers "
                  f"{s[f'{label}_served_forkpool_2_s']:.1f} s "
                  f"({s[f'{label}_speedup_served_forkpool_2']:.2f} x the cold default)"
                  + ("" if label == "study" else
                     f"; 1 -> 2 workers {s[f'{label}_speedup_served_forkpool_1_to_2']:.2f} x faster"))
            if label != "study":
                print(f"    forkpool on 1 worker {s[f'{label}_forkpool_1_s']:.1f} s -> 2 workers "
                      f"{s[f'{label}_speedup_forkpool_1_to_2']:.2f} x faster; CPU time "
                      f"{s[f'{label}_forkpool_1_cpu_s']:.1f} -> {s[f'{label}_forkpool_2_cpu_s']:.1f} s "
                      f"({s[f'{label}_cpu_forkpool_2_over_1']:.2f} x), "
                      f"{s[f'{label}_cores_busy_forkpool_2']:.2f} cores busy on average")
        print(f"  the most 2 workers could gain, sampled between the rounds: "
              f"{s['max_speedup_2_workers_between_rounds']:.2f} x")
        print(f"  a sweep command besides its runs (one 1 deg turn): default launcher "
              f"{s['sweep1_tiny_default_s']:.2f} s, forkpool {s['sweep1_tiny_forkpool_2_s']:.2f} s, "
              f"forkpool on the warm server {s['sweep1_tiny_served_forkpool_2_s']:.2f} s")
        print(f"  logging adds {100 * s['sweep8_logging_share']:.1f} % to the 8-run sweep "
              f"({s['sweep8_logoff_default_s']:.1f} s with log=off)")
    print(f"written to {args.out}")
    return result


if __name__ == "__main__":
    main()
