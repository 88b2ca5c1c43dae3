"""Study stage: the source's whole study in one process, its steps declared as data.

Per speed: basic sweep -> fit of a, b -> alpha pass 1 (a, b alone) -> fit -> alpha pass 2 ->
fit -> ... -> compensated sweep (-> held-out sweep); then one report over everything
(``study_steps``). Each step knows the exact runs it made or reused, and the steps after it
read those and nothing else: runs in the same folders from other settings are left alone. A
step is skipped when its outputs are current (its manifest's fingerprint of its definition,
its inputs, the run settings and the code matches, and every output verifies). The sweeps go
through the Hydra launcher the command was given (``hydra/launcher=joblib`` runs them in
parallel), each job checked before the first starts.
"""

from __future__ import annotations

import hashlib
import json
import logging
import shutil
import sys
import time
from dataclasses import asdict, dataclass, field
from pathlib import Path

from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf
from tqdm import tqdm

from frtv_dart.params import ConfigError
from pipeline import files, launching
from pipeline.coefficients import read_coefficients
from pipeline.config import DriveConfig, StudyConfig, run_settings, to_dataclass
from pipeline.naming import format_number
from pipeline.outputs import STUDY_MANIFEST
from pipeline.rundir import RunFolder, RunFolderError, code_version
from pipeline.stages import fit as fit_stage
from pipeline.stages import index as index_stage

log = logging.getLogger("frtv")

MANIFEST = "step.json"
# Settings the study decides for its sweeps; every other override the user gave is passed on.
_OWN_KEYS = ("stage", "study", "steering", "run.radius_m", "run.speed_m_s", "fit.", "report.",
             "index.", "calibrate", "hydra.", "route", "drive.driver", "drive.speed_m_s",
             "drive.coefficients", "drive.use_alpha")
# Of those, the ones a user may give expecting the study to follow, and where to say it.
_DECIDED = {"run.radius_m": "give study.radii_m instead",
            "run.speed_m_s": "give study.speeds_m_s instead",
            "drive.speed_m_s": "give study.speeds_m_s instead",
            "drive.driver": "give study.drivers instead", "route": "give study.routes instead",
            "drive.coefficients": "it fits its own", "drive.use_alpha": "it drives both ways"}


@dataclass(frozen=True)
class Step:
    """One step of a study: what it is, which steps it reads, and its folder.

    Attributes:
        name: the step's folder, relative to the study (``v0.7/basic``).
        kind: ``sweep``, ``fit`` or ``report``.
        role: what its runs are (basic, alpha_pass, compensated, heldout) or fit/report.
        inputs: names of the steps it reads.
        radii_m, speed_m_s, law, use_alpha: a sweep's runs.
        coefficients_from: the fit step whose coefficients a compensated sweep drives with.
        basic_from, alpha_from: a fit's basic sweep and its alpha passes, in order.
        ground: the conf/ground/ option a sweep runs on (None: the command's ground).
        refine_b: whether a fit's alpha passes refine b as well.
        max_theta_deg: where a sweep's turns end (None: the command's run.max_theta_deg).
        routes, drivers: a route sweep's routes (conf/route/ options) and drivers.
    """

    name: str
    kind: str
    role: str
    inputs: tuple[str, ...] = ()
    radii_m: tuple[float, ...] = ()
    speed_m_s: float = 0.0
    law: str = "basic"
    use_alpha: bool = True
    coefficients_from: str | None = None
    basic_from: str | None = None
    alpha_from: tuple[str, ...] = ()
    ground: str | None = None
    refine_b: bool = False
    max_theta_deg: float | None = None
    routes: tuple[str, ...] = ()
    drivers: tuple[str, ...] = ()


def speed_folder(speed_m_s: float) -> str:
    """Folder of one speed's part of a study."""
    return f"v{format_number(speed_m_s)}"


def study_steps(study: StudyConfig) -> list[Step]:
    """The study as data: every step with its inputs, in an order that respects them. With
    ``study.grounds``, the steps of every ground (in its own folder), then the transfer of each
    ground's coefficients to every other ground."""
    steps: list[Step] = []
    final_fits: dict[tuple[str | None, float], str] = {}
    for ground in study.grounds or [None]:
        for speed in study.speeds_m_s:
            base = f"{ground}/{speed_folder(speed)}" if ground else speed_folder(speed)
            steps += _speed_steps(study, base, speed, ground, final_fits)
    for target in study.grounds if len(study.grounds) > 1 and study.transfer else []:
        for source in study.grounds:
            for speed in study.speeds_m_s:
                if source != target:
                    steps.append(Step(f"{target}/{speed_folder(speed)}/transfer_from_{source}",
                                      "sweep", "transfer", inputs=(final_fits[source, speed],),
                                      radii_m=tuple(float(r) for r in study.radii_m),
                                      speed_m_s=speed, law="compensated",
                                      use_alpha=study.alpha_passes > 0,
                                      coefficients_from=final_fits[source, speed],
                                      ground=target, max_theta_deg=study.max_theta_deg))
    steps.append(Step("report", "report", "report", inputs=tuple(s.name for s in steps)))
    return steps


def _speed_steps(study: StudyConfig, base: str, speed: float, ground: str | None,
                 final_fits: dict) -> list[Step]:
    """One speed's part of a study on one ground: basic, fits, alpha passes, compensated."""
    radii = tuple(float(r) for r in study.radii_m)
    theta = study.max_theta_deg
    basic = Step(f"{base}/basic", "sweep", "basic", radii_m=radii, speed_m_s=speed,
                 ground=ground, max_theta_deg=theta)
    fit = Step(f"{base}/fit_ab", "fit", "fit", inputs=(basic.name,), basic_from=basic.name)
    steps = [basic, fit]
    passes: list[str] = []
    for k in range(1, study.alpha_passes + 1):
        alpha_pass = Step(f"{base}/alpha_{k}", "sweep", "alpha_pass", inputs=(fit.name,),
                          radii_m=radii, speed_m_s=speed, law="compensated", use_alpha=k > 1,
                          coefficients_from=fit.name, ground=ground, max_theta_deg=theta)
        passes.append(alpha_pass.name)
        name = f"{base}/fit" if k == study.alpha_passes else f"{base}/fit_alpha_{k}"
        fit = Step(name, "fit", "fit", inputs=(basic.name, *passes), basic_from=basic.name,
                   alpha_from=tuple(passes), refine_b=study.refine_b)
        steps += [alpha_pass, fit]
    use_alpha = study.alpha_passes > 0
    steps.append(Step(f"{base}/compensated", "sweep", "compensated", inputs=(fit.name,),
                      radii_m=radii, speed_m_s=speed, law="compensated", use_alpha=use_alpha,
                      coefficients_from=fit.name, ground=ground, max_theta_deg=theta))
    if study.heldout_radii_m:
        steps.append(Step(f"{base}/heldout", "sweep", "heldout", inputs=(fit.name,),
                          radii_m=tuple(float(r) for r in study.heldout_radii_m),
                          speed_m_s=speed, law="compensated", use_alpha=use_alpha,
                          coefficients_from=fit.name, ground=ground, max_theta_deg=theta))
    if study.routes:
        steps.append(Step(f"{base}/routes", "sweep", "route", inputs=(fit.name,),
                          speed_m_s=speed, use_alpha=use_alpha, coefficients_from=fit.name,
                          ground=ground, routes=tuple(study.routes),
                          drivers=tuple(study.drivers)))
    final_fits[ground, speed] = fit.name
    return steps


@dataclass
class StepResult:
    """What a step made: its runs (sweeps) or its file (fits, report), and its fingerprint."""

    fingerprint: str
    runs: list[dict] = field(default_factory=list)
    path: str | None = None


def _fingerprint(*parts) -> str:
    text = json.dumps(parts, sort_keys=True, default=str)
    return hashlib.sha256(text.encode()).hexdigest()[:16]


class StudyRunner:
    """Runs a study's steps into its folder, each skipped when current."""

    def __init__(self, study: StudyConfig, steps: list[Step], out_dir: Path,
                 passed_on: list[str], hydra_overrides: list[str], settings_key: str,
                 grounds: dict[str, dict] | None = None,
                 routes: dict[str, dict] | None = None) -> None:
        self.study, self.steps, self.out_dir = study, steps, out_dir
        self.grounds = grounds or {}
        self.routes = routes or {}  # route steps: the routes' values and the drive settings
        self.passed_on, self.hydra_overrides = passed_on, hydra_overrides
        self.settings_key = settings_key
        self.results: dict[str, StepResult] = {}
        self.failed: list[str] = []
        self._stale_report_removed = False

    # ---------------------------------------------------------------------------- currency
    def _manifest(self, step: Step) -> Path:
        return self.out_dir / step.name / MANIFEST

    def _current(self, step: Step, fingerprint: str) -> StepResult | None:
        try:
            manifest = json.loads(self._manifest(step).read_text())
        except (OSError, ValueError):
            return None
        if manifest.get("fingerprint") != fingerprint:
            return None
        result = StepResult(fingerprint, runs=manifest.get("runs", []),
                            path=manifest.get("path"))
        for run in result.runs:
            if not RunFolder(self.out_dir / run["folder"]).is_current(run["run_id"]):
                return None
        if result.path and not (self.out_dir / result.path).exists():
            return None
        if step.kind == "fit":
            try:
                read_coefficients(self.out_dir / result.path)
            except ConfigError:
                return None
        return result

    def _write_manifest(self, step: Step, result: StepResult) -> None:
        files.write_json(self._manifest(step), {"step": asdict(step),
                                                "fingerprint": result.fingerprint,
                                                "runs": result.runs, "path": result.path})

    def fingerprint(self, step: Step) -> str:
        inputs = [self.results[name].fingerprint for name in step.inputs]
        ground = self.grounds.get(step.ground) if step.ground else None
        routes = self.routes if step.routes else None
        return _fingerprint(asdict(step), inputs, self.settings_key, ground, routes,
                            code_version())

    # ---------------------------------------------------------------------------- steps
    def run(self) -> None:
        started = time.time()
        for k, step in enumerate(self.steps, start=1):
            fingerprint = self.fingerprint(step)
            result = self._current(step, fingerprint)
            ran = result is None
            meter = tqdm.format_meter(k - 1, len(self.steps), time.time() - started,
                                      bar_format="{n_fmt}/{total_fmt} steps [{elapsed}<{remaining}]")
            if result is not None:
                log.info(f"study [{meter}]: {step.name} is current, skipped")
            else:
                log.info(f"study [{meter}]: {step.name}")
                if step.kind != "report" and not self._stale_report_removed:
                    # The report describes the study before this step: gone until the report
                    # step writes the new one (a study that fails on the way leaves none).
                    shutil.rmtree(self.out_dir / "report", ignore_errors=True)
                    self._stale_report_removed = True
                result = getattr(self, f"_{step.kind}")(step, fingerprint)
                self._write_manifest(step, result)
            self.results[step.name] = result
            write_study_manifest(self)
            if step.kind == "sweep" and ran:
                write_study_tables(self)  # the tables list what study.json lists, step by step
            if step.kind == "sweep":
                self.failed += [f"{r['folder']}: {r['status']} {r.get('reason', '')}".strip()
                                for r in result.runs if r["status"] != "completed"]

    def _sweep(self, step: Step, fingerprint: str) -> StepResult:
        sweep_dir = self.out_dir / step.name
        passed_on = self.passed_on
        if step.ground:  # the study's ground, and none of the command's ground settings
            passed_on = [o for o in passed_on if not o.lstrip("+~").startswith("ground")]
            passed_on = [*passed_on, f"ground={step.ground}"]
        if step.max_theta_deg is not None:
            passed_on = [o for o in passed_on if not o.lstrip("+~").startswith(
                "run.max_theta_deg")] + [f"run.max_theta_deg={step.max_theta_deg!r}"]
        coefficients = (self.out_dir / self.results[step.coefficients_from].path
                        if step.coefficients_from else None)
        if step.role == "route":
            overrides = [*passed_on, "stage=route", "route=" + ",".join(step.routes),
                         "drive.driver=" + ",".join(step.drivers),
                         f"drive.speed_m_s={step.speed_m_s!r}",
                         f"drive.coefficients={coefficients}",
                         f"drive.use_alpha={str(step.use_alpha).lower()}"]
        else:
            overrides = [*passed_on, "stage=simulate", f"steering={step.law}",
                         f"run.speed_m_s={step.speed_m_s!r}",
                         "run.radius_m=" + ",".join(repr(r) for r in step.radii_m)]
        if step.law == "compensated":
            overrides += [f"steering.coefficients={coefficients}",
                          f"steering.use_alpha={str(step.use_alpha).lower()}"]
        outcomes = launching.run_sweep(overrides, [*self.hydra_overrides,
                                                   f"hydra.sweep.dir={sweep_dir}"],
                                       sweep_dir, label=f"study {step.name}")
        errors = [o.describe() for o in outcomes if not o.ok]
        if errors:
            raise StudyFault(f"{step.name}: jobs failed: " + "; ".join(errors))
        runs = [{"folder": str(Path(o.result["folder"]).relative_to(self.out_dir.resolve())),
                 "run_id": o.result["run_id"], "status": o.result["status"],
                 "reason": o.result.get("reason", "")} for o in outcomes]
        return StepResult(fingerprint, runs=runs)

    def loaded_runs(self, name: str):
        """The verified runs a step made (raises StudyFault naming one that does not verify)."""
        loaded = []
        for run in self.results[name].runs:
            try:
                loaded.append(RunFolder(self.out_dir / run["folder"]).load())
            except RunFolderError as exc:
                raise StudyFault(f"{name}: {exc}") from None
        return loaded

    def _fit(self, step: Step, fingerprint: str) -> StepResult:
        basic = self.loaded_runs(step.basic_from)
        passes = [self.loaded_runs(name) for name in step.alpha_from]
        for name, runs in [(step.basic_from, basic)] + list(zip(step.alpha_from, passes)):
            bad = [r.folder.name for r in runs if r.record.status != "completed"]
            if bad:
                raise StudyFault(f"{step.name} cannot fit: runs of {name} did not complete: "
                                 + ", ".join(bad))
        try:
            inputs = fit_stage.inputs_from_runs(basic, passes, key=step.basic_from,
                                                refine_b=step.refine_b)
            coefficients = fit_stage.fit(inputs)
        except ConfigError as exc:
            raise StudyFault(f"{step.name}: {exc}") from None
        path = fit_stage.write_fit(coefficients, self.out_dir / step.name)
        log.info(f"{fit_stage.headline(coefficients)} -> {path}")
        return StepResult(fingerprint, path=str(path.relative_to(self.out_dir)))

    def _report(self, step: Step, fingerprint: str) -> StepResult:
        from pipeline.stages import report
        write_study_tables(self)
        report.write_report(report.load_study(self.out_dir), self.out_dir / "report")
        return StepResult(fingerprint, path="report/report.html")


class StudyFault(RuntimeError):
    """A step of the study could not go on; the message names the step and the runs."""


def study_run_rows(runner: StudyRunner) -> dict[Path, dict]:
    """Per run folder of the study: the step it belongs to and what its runs are."""
    rows = {}
    for step in runner.steps:
        if step.kind != "sweep":
            continue
        for run in runner.results[step.name].runs if step.name in runner.results else []:
            rows[(runner.out_dir / run["folder"]).resolve()] = {
                "step": step.name, "role": step.role,
                "ground_option": step.ground or "", "speed_m_s_step": step.speed_m_s}
    return rows


def write_study_tables(runner: StudyRunner) -> None:
    """The study-wide runs.parquet / runs.csv and samples.parquet: every run of the study
    exactly once (and nothing else), paths relative to the study folder."""
    rows = study_run_rows(runner)
    runs, samples, segments = index_stage.tables(list(rows), runner.out_dir, extra=rows)
    index_stage.write_tables(runner.out_dir, runs, samples, segments)


def write_study_manifest(runner: StudyRunner) -> None:
    """study.json: the study's settings, its steps and the exact runs and files of each."""
    files.write_json(runner.out_dir / STUDY_MANIFEST, {
        "format": "frtv-dart/study", "study": asdict(runner.study),
        "code_version": code_version(), "passed_on": runner.passed_on,
        "steps": [{"step": asdict(s), "runs": runner.results[s.name].runs,
                   "path": runner.results[s.name].path} for s in runner.steps
                  if s.name in runner.results]})


def _passed_on() -> tuple[list[str], list[str]]:
    """The user's overrides the study gives its sweeps, and its launcher overrides."""
    hc = HydraConfig.get()
    task = [o for o in hc.overrides.task if not o.lstrip("+~").startswith(_OWN_KEYS)]
    launcher = [o for o in hc.overrides.hydra
                if o.startswith(("hydra/launcher=", "hydra.launcher.",
                                 "hydra.sweeper.max_batch_size="))]
    return task, launcher


@dataclass
class StudyJob:
    study: StudyConfig
    settings_key: str
    grounds: dict[str, dict]
    routes: dict[str, dict]

    def run(self, out_dir: Path) -> int:
        out_dir.mkdir(parents=True, exist_ok=True)
        passed_on, launcher = _passed_on()
        if self.study.launcher and not any(o.startswith("hydra/launcher=") for o in launcher):
            launcher = [f"hydra/launcher={self.study.launcher}", *launcher]
        runner = StudyRunner(self.study, study_steps(self.study), out_dir.resolve(), passed_on,
                             launcher, self.settings_key, self.grounds, self.routes)
        try:
            runner.run()
        except StudyFault as exc:
            _list_failed(runner.failed)
            sys.stderr.write(f"error: study: {exc}\n")
            raise SystemExit(1) from None
        if runner.failed:
            _list_failed(runner.failed)
            raise SystemExit(1)
        log.info(f"study: done -> {out_dir} (report: {out_dir / 'report' / 'report.html'})")
        return 0


def _list_failed(failed: list[str]) -> None:
    if failed:
        sys.stderr.write("error: these runs of the study did not complete:\n"
                         + "".join(f"  {item}\n" for item in failed))


def prepare(cfg: DictConfig) -> StudyJob:
    """Check the study's settings and the run settings it gives every run."""
    study = to_dataclass(cfg, "study", StudyConfig)
    if HydraConfig.initialized():  # a setting the study decides would be silently ignored
        for override in HydraConfig.get().overrides.task:
            key = override.lstrip("+~").split("=", 1)[0]
            if key in _DECIDED:
                raise ConfigError(f"{key} is decided by the study: {_DECIDED[key]}, or "
                                  "choose a single run's stage (stage=simulate, stage=route)")
    if study.launcher:
        _check_launcher(study.launcher)
    settings = run_settings(cfg)  # the run settings every run of the study shares
    _check_study_runs(study, settings)
    if cfg.steering.law != "basic":
        raise ConfigError("steering must be basic for a study (the study decides which runs "
                          "are compensated), got steering.law=compensated")
    from pipeline.stages.simulate import build_sinks
    build_sinks(cfg)
    from pipeline.outputs import job_output_dir, writable_folder
    writable_folder(job_output_dir(cfg), "hydra.run.dir")
    hydra_node = cfg.get("hydra") or (HydraConfig.get() if HydraConfig.initialized() else None)
    if hydra_node is not None:  # the study's sweeps take the command's batch size
        from pipeline.sweeps import batch_size
        batch_size(hydra_node.sweeper.get("max_batch_size"))
    # What every run shares besides what the study decides: changes it, and steps re-run.
    shared = {"physics": {k: v for k, v in settings.physics().items()
                          if k != "run" and not (study.grounds and k in ("ground", "sim"))},
              "run": {k: v for k, v in asdict(settings.run).items()
                      if k not in ("radius_m", "speed_m_s")},
              # The command's sim settings as given (a ground's own study resolves dt itself).
              "sim": OmegaConf.to_container(cfg.sim, resolve=True),
              "log": OmegaConf.to_container(cfg.log, resolve=True)}
    routes = {}
    if study.routes:  # checked now, not once the fits are done; changes re-run the route steps
        drive = OmegaConf.to_container(cfg.drive, resolve=True)
        drive = {k: v for k, v in drive.items()
                 if k not in ("driver", "speed_m_s", "coefficients", "use_alpha")}
        to_dataclass(OmegaConf.create({"drive": {**drive, "driver": "tracker"}}), "drive",
                     DriveConfig)
        routes = {"drive": drive, "routes": {r: _route_values(r, settings.vehicle)
                                             for r in study.routes}}
    return StudyJob(study=study, settings_key=_fingerprint(shared),
                    grounds={g: _ground_values(g) for g in study.grounds}, routes=routes)


def _check_study_runs(study: StudyConfig, settings) -> None:
    """Every turn the study will drive (each radius at each speed, to its swept angle) must be
    a valid run on the command's ground: refused now, naming the study's setting, not when its
    sweep starts."""
    from dataclasses import replace

    from frtv_dart.params import resolve_sim
    theta = study.max_theta_deg or settings.run.max_theta_deg
    for key, radii in (("study.radii_m", study.radii_m),
                       ("study.heldout_radii_m", study.heldout_radii_m)):
        for radius in radii:
            for speed in study.speeds_m_s:
                try:
                    run = replace(settings.run, radius_m=float(radius), speed_m_s=float(speed),
                                  max_theta_deg=float(theta),
                                  theta_step_deg=min(settings.run.theta_step_deg, float(theta)))
                    resolve_sim(settings.vehicle, settings.ground, settings.sim, run)
                except ConfigError as exc:
                    raise ConfigError(f"{key}: the turn at R = {radius:g} m and "
                                      f"{speed:g} m/s (study.speeds_m_s) to {theta:g} deg is "
                                      f"refused: {exc}") from None


def _check_launcher(option: str) -> None:
    """study.launcher must be a hydra/launcher option (checked before the study starts)."""
    from hydra.core.global_hydra import GlobalHydra
    if not GlobalHydra.instance().is_initialized():
        return
    options = GlobalHydra.instance().config_loader().get_group_options("hydra/launcher")
    if option not in options:
        raise ConfigError(f"study.launcher must be null or one of {', '.join(options)} "
                          f"(hydra/launcher options), got '{option}'")
    from hydra.types import RunMode
    try:  # an option whose plugin is not installed (ray_local without the [ray] extra)
        GlobalHydra.instance().config_loader().load_configuration(
            config_name="config", overrides=[f"hydra/launcher={option}"],
            run_mode=RunMode.MULTIRUN)
    except Exception as exc:
        from pipeline.errors import one_line
        raise ConfigError(f"study.launcher={option} cannot be loaded: {one_line(exc)} "
                          "(is its launcher plugin installed?)") from None


def _route_values(option: str, vehicle) -> dict:
    """The values of a conf/route/ option, checked for the vehicle."""
    from frtv_dart.routes import RouteParams
    node = _compose_group("route", option, "study.routes")
    route = RouteParams(name=node.get("name"), segments=list(node.get("segments") or []))
    route.check_for(vehicle)
    return asdict(route)


def _compose_group(group: str, option: str, key: str) -> dict:
    """A config group option's resolved values (raises ConfigError naming ``key``)."""
    from hydra import compose
    from hydra.errors import HydraException
    try:
        cfg = compose(config_name="config", overrides=[f"{group}={option}"])
    except HydraException as exc:
        from pipeline.errors import one_line
        raise ConfigError(f"{key}: {one_line(exc)}") from None
    return OmegaConf.to_container(cfg[group], resolve=True)


def _ground_values(option: str) -> dict:
    """The resolved values of a conf/ground/ option, checked (its changes re-run its steps)."""
    from frtv_dart.ground import ground_params
    return asdict(ground_params(_compose_group("ground", option, "study.grounds")))
