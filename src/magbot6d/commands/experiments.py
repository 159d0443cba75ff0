"""CLI: ``experiment accuracy|control-params|payload|gear-calibration|all`` (``calibrate gear-ratio`` and
``analyze accuracy``, which work on a user's measured data, are in :mod:`magbot6d.commands.measured`).

Each study writes ``report.md``, PNG plots and ``metrics.json`` into ``--out`` (default
``runs/<study>-<UTC time>/``); ``--json`` prints the metrics as one JSON object on stdout and nothing else
(progress bars go to stderr). Heavy imports stay inside the functions.
"""

from __future__ import annotations

import json
import subprocess
import sys
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from pathlib import Path
from typing import TYPE_CHECKING, Annotated, NotRequired, TypedDict

import typer
from rich.table import Table

from magbot6d.commands.app import err, experiment_app, out, user_errors
from magbot6d.commands.workers import RayOption, WorkersOption, execution
from magbot6d.files import atomic_write_text, json_text, write_json

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.backends.base import Backend
    from magbot6d.experiments.payload_placement import Place
    from magbot6d.geometry import Plant

OutOption = Annotated[
    Path | None, typer.Option("--out", help="Output folder (default: runs/<study>-<UTC time>/).", show_default=False)
]
SeedOption = Annotated[int, typer.Option("--seed", min=0, max=2**32 - 1, help="Random seed (noise, kicks, fit sets).")]
BackendOption = Annotated[
    str, typer.Option("--backend", help="Where the study runs: sim, or ads (a real TwinCAT machine; see docs).")
]
PlcOption = Annotated[str | None, typer.Option("--plc", help="AMS net id of the PLC (--backend ads).")]
IpOption = Annotated[str | None, typer.Option("--ip", help="PLC address, optionally ip:port (--backend ads).")]
JsonOut = Annotated[bool, typer.Option("--json", help="Print the metrics as one JSON object on stdout, nothing else.")]
PlantOpt = Annotated[str | None, typer.Option("--plant", help="Plant TOML file or 'lab' (default: the lab).")]
ProgressOpt = Annotated[bool, typer.Option("--progress/--no-progress", help="Progress bars on stderr.")]


def _plant(name: str | None) -> Plant:
    from magbot6d.config import load_plant

    return load_plant(name or "lab")


def _emit(metrics: Mapping[str, object], as_json: bool, out_dir: Path, lines: list[str]) -> None:
    from magbot6d.experiments.runner import clean_json

    if as_json:
        sys.stdout.write(json_text(clean_json(metrics)) + "\n")
        return
    for line in lines:
        out.print(line)
    out.print(f"report: {out_dir / 'report.md'}")


def _prepare(out_dir: Path | None, study: str, backend: str, plc: str | None = None, ip: str | None = None) -> Path:
    from magbot6d.experiments.runner import check_backend, resolve_out_dir

    check_backend(backend, study, plc, ip)
    return resolve_out_dir(out_dir, study)


def plant_path(name: str | None) -> str | None:
    """The plant TOML file a ``--plant`` value names: None for the bundled lab (no option or ``lab``: no file)."""
    return None if name in (None, "lab") else name


def _open_machine(backend: str, plant: str | None, plant_obj: Plant, plc: str | None, ip: str | None) -> Backend:
    """The real machine's backend (``--backend ads --plc --ip``), to be closed by the caller."""
    from magbot6d.backends.factory import open_backend

    return open_backend(backend, plant=plant_obj, plant_path=plant_path(plant), plc=plc, ip=ip)


@experiment_app.command("accuracy")
@user_errors
def accuracy_command(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    backend: BackendOption = "sim",
    as_json: JsonOut = False,
    plant: PlantOpt = None,
    identify: Annotated[
        bool, typer.Option("--identify", help="Re-identify the hardware-like parameters first (several minutes).")
    ] = False,
    quick: Annotated[bool, typer.Option("--quick", help="A tiny protocol (smoke test, seconds).")] = False,
    progress: ProgressOpt = True,
    plc: PlcOption = None,
    ip: IpOption = None,
    workers: WorkersOption = None,
    ray: RayOption = None,
) -> None:
    """Positioning accuracy (single-axis protocol + three multi-axis motions): ideal and hardware-like sim vs paper;
    with --backend ads the protocol runs on the machine (platform pose from the movers' FK).

    On sim every row (and each identification evaluation's rows) is an independent simulation: --workers and --ray
    spread them, with the same figures on any number of workers. A machine runs its rows one after another."""
    from magbot6d.experiments.accuracy import ROW_TITLES, run_accuracy
    from magbot6d.experiments.accuracy_results import figure
    from magbot6d.experiments.machine import PLATFORM_SOURCE

    folder = _prepare(out_dir, "accuracy", backend, plc, ip)
    run_on = execution(workers, ray)
    if identify and backend != "sim":
        from magbot6d.errors import ConfigError

        raise ConfigError("--identify fits the hardware-like simulation; it does not apply to --backend ads")
    plant_obj = _plant(plant)
    with _study_backend(backend, plant, plant_obj, plc, ip) as machine:
        metrics = run_accuracy(
            folder,
            machine,
            plant=plant_obj,
            seed=seed,
            identify=identify,
            quick=quick,
            progress=progress,
            backend_name=backend,
            execution=run_on if backend == "sim" else None,
        )
    lines = []
    if not as_json:
        arms = metrics["arms"]
        mover_fk = metrics["platform_source"] == PLATFORM_SOURCE
        title = "Positioning accuracy: mean abs. error ± std" + (" (platform from the movers' FK)" if mover_fk else "")
        table = Table(title=title, title_justify="left")
        for column in ("row", *(a["title"] for a in arms.values()), "paper (hardware)"):
            table.add_column(column, justify="right" if column != "row" else "left")
        for name, row in metrics["rows"].items():
            table.add_row(
                ROW_TITLES[name],
                *(f"{f['mae']:.4f} ± {f['std']:.4f} {f['unit']}" for f in (figure(row, k) for k in (*arms, "paper"))),
            )
        out.print(table)
        for label, arm in arms.items():
            if arm["kind"] == "prediction":
                order = metrics["orderings"][label]
                lines.append(
                    f"{label.replace('_', '-')} orderings: "
                    + ", ".join(f"{k} {'yes' if v['holds'] else 'no'} ({v['ratio']:.2f})" for k, v in order.items())
                )
        if mover_fk:
            lines.append(
                "note: a mover-based estimate, without the mechanism's own errors (play, belts, print); for the "
                "paper's figures merge motion capture into each record.csv and run `magbot6d analyze accuracy`"
            )
    _emit(metrics, as_json, folder, lines)


@experiment_app.command("control-params")
@user_errors
def control_params_command(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    backend: BackendOption = "sim",
    as_json: JsonOut = False,
    plant: PlantOpt = None,
    duration: Annotated[
        float, typer.Option("--duration", min=0.1, max=600.0, help="Hold time per run, s (0.1-600).")
    ] = 4.0,
    progress: ProgressOpt = True,
    plc: PlcOption = None,
    ip: IpOption = None,
    param_set: Annotated[
        int | None,
        typer.Option(
            "--set", min=0, max=99, help="--backend ads: the parameter set configured in the XPlanar driver (reported)."
        ),
    ] = None,
) -> None:
    """Parameter set 0 vs 2 with 1 kg (and set 1 empty): mover 1 alpha torque and the oscillation detector, the
    platform alpha beside them where the backend knows it; on a machine one hold with the configured set."""
    from magbot6d.experiments.control_params import run_control_params

    folder = _prepare(out_dir, "control-params", backend, plc, ip)
    _refuse_other_backend(backend, machine_only={"--set": param_set})  # the simulation runs sets 0, 1 and 2
    plant_obj = _plant(plant)
    with _study_backend(backend, plant, plant_obj, plc, ip) as machine:
        result = run_control_params(
            folder,
            machine,
            plant=plant_obj,
            seed=seed,
            duration=duration,
            param_set=param_set,
            progress=progress,
            backend_name=backend,
        )
    metrics = result.to_json()
    lines = []
    if not as_json:
        from math import isfinite

        table = Table(title="Control parameter sets (after settling)", title_justify="left")
        for column in ("set", "payload", "torque RMS [Nm]", "dominant [Hz]", "torque detector", "α RMS [deg]"):
            table.add_column(column, justify="right")
        for name, s in result.sets.items():
            table.add_row(
                name,
                "–" if s.payload_kg is None else f"{s.payload_kg:g} kg",
                f"{s.torque_rms_nm:.4g}",
                f"{s.dominant_hz:.1f}" if isfinite(s.dominant_hz) else "–",  # NaN: no peak in a still signal
                "oscillating" if s.torque_detector_oscillating else "stable",
                "–" if s.alpha_rms_deg is None else f"{s.alpha_rms_deg:.4g}",
            )
        out.print(table)
        if result.reproduces_paper is not None:
            lines.append(f"reproduces the paper: {'yes' if result.reproduces_paper else 'no'}")
        lines.append(metrics["platform_alpha_note"])
    _emit(metrics, as_json, folder, lines)


@contextmanager
def _study_backend(
    backend: str, plant: str | None, plant_obj: Plant, plc: str | None, ip: str | None
) -> Iterator[Backend | None]:
    """The machine a study runs on, closed afterwards; None for ``--backend sim`` (the study builds its own
    simulated plant: its scene, seeds and assumed sensor noise are part of the study)."""
    if backend == "sim":
        yield None
        return
    machine = _open_machine(backend, plant, plant_obj, plc, ip)
    try:
        yield machine
    finally:
        machine.close()


@experiment_app.command("payload")
@user_errors
def payload_command(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    backend: BackendOption = "sim",
    as_json: JsonOut = False,
    plant: PlantOpt = None,
    train: Annotated[
        int | None,
        typer.Option(
            "--train", min=2, max=10000, help="Runs in the estimator's fit set (default 40).", show_default=False
        ),
    ] = None,
    quick: Annotated[
        bool | None, typer.Option("--quick", help="Smaller fit and test sets (smoke test).", show_default=False)
    ] = None,
    progress: ProgressOpt = True,
    plc: PlcOption = None,
    ip: IpOption = None,
    mass: Annotated[
        float | None,
        typer.Option("--mass", min=0.001, max=10.0, help="--backend ads: the payload you place, kg (default 0.5)."),
    ] = None,
    grid_spacing: Annotated[
        float | None,
        typer.Option(
            "--grid-spacing",
            min=1.0,
            max=500.0,
            help="--backend ads: spacing of the grid on your platform, mm (default 60).",
        ),
    ] = None,
    hold: Annotated[
        float | None,
        typer.Option("--hold", min=0.1, max=600.0, help="--backend ads: hold per placement, s (default 3)."),
    ] = None,
    settle: Annotated[
        float | None,
        typer.Option("--settle", min=0.0, max=600.0, help="--backend ads: start of each hold left out, s (default 1)."),
    ] = None,
) -> None:
    """0.5 kg on a 3 x 3 grid: Delta_F (Eq. 8), PCA, and a position/mass estimator from the movers' wrenches;
    with --backend ads a person places the payload at each position (prompts on stderr, Enter on stdin)."""
    from magbot6d.experiments import payload as pl

    folder = _prepare(out_dir, "payload", backend, plc, ip)
    _refuse_other_backend(
        backend,
        sim_only={"--train": train, "--quick": quick},
        machine_only={"--mass": mass, "--grid-spacing": grid_spacing, "--hold": hold, "--settle": settle},
    )
    # PayloadPlacement: the simulation edits its scene; on a machine a person places it, asked at a prompt
    place = None if backend == "sim" else _placement_by_hand()
    plant_obj = _plant(plant)
    options: PayloadOptions = {"quick": bool(quick)}
    if train is not None:
        options["train"] = train
    if mass is not None:
        options["mass"] = mass
    if grid_spacing is not None:
        options["spacing"] = grid_spacing * 1e-3
    if hold is not None:
        options["hold"] = hold
    if settle is not None:
        options["settle"] = settle
    with _study_backend(backend, plant, plant_obj, plc, ip) as machine:
        target = None if machine is None or place is None else pl.ManualPlacement(machine, place)
        result = pl.run_payload(
            folder, target, plant=plant_obj, seed=seed, progress=progress, backend_name=backend, **options
        )
    if place is not None:
        err.print("done: take the payload off the platform")
    metrics = result.to_json()
    e = metrics["estimate"]
    grid = metrics["pca_grid"]["affine_r_squared"]
    lines = [
        "PCA explained variance: " + ", ".join(f"{v:.4f}" for v in metrics["pca_explained_variance"]),
        "importance: "
        + ", ".join(f"{k} {v:.3f}" for k, v in sorted(metrics["importance"].items(), key=lambda kv: -kv[1])),
        f"grid from (PC1, PC2), affine R²: x {grid['x']:.4f}, y {grid['y']:.4f}",
        "estimate: not fitted (needs dozens of random placements and several masses)"
        if e is None
        else f"estimate: position error median {e['position_error_mm']['median']:.3f} mm, max "
        f"{e['position_error_mm']['max']:.3f} mm; mass error median {e['mass_error_g']['median']:.2f} g, max "
        f"{e['mass_error_g']['max']:.2f} g",
    ]
    _emit(metrics, as_json, folder, lines)


class PayloadOptions(TypedDict, total=False):
    """The options ``experiment payload`` passes on to :func:`~magbot6d.experiments.payload.run_payload` (only those
    given: the study's defaults stand for the others)."""

    quick: bool
    train: int
    mass: float
    spacing: float
    hold: float
    settle: float


class AllSummary(TypedDict):
    """What ``experiment all --json`` prints (and writes as ``metrics.json``)."""

    studies: dict[str, dict[str, object]]
    """Each study's own JSON object, or ``{"error", "out"}`` where it failed."""
    out_dir: str
    failed: list[str]
    skipped: NotRequired[dict[str, str]]
    """On a machine: the studies not run there, with the reason."""


def _refuse_other_backend(
    backend: str, *, sim_only: dict[str, object] | None = None, machine_only: dict[str, object] | None = None
) -> None:
    """Refuse the options given (value not None; option string to value) that do not apply on ``backend``:
    ``machine_only`` ones on the simulation, ``sim_only`` ones on a real machine. ConfigError naming them."""
    on_sim = backend == "sim"
    given = [name for name, value in ((machine_only if on_sim else sim_only) or {}).items() if value is not None]
    if not given:
        return
    from magbot6d.errors import ConfigError

    names, verb = ", ".join(given), "applies" if len(given) == 1 else "apply"
    if on_sim:
        raise ConfigError(f"{names} {verb} to a real machine (--backend ads), not to --backend {backend}")
    raise ConfigError(
        f"{names} {verb} to the simulation (--backend sim) only: simulation options do not apply to --backend "
        f"{backend}; drop {'it' if len(given) == 1 else 'them'}"
    )


def _interactive() -> bool:
    """Whether a person can answer on stdin (a terminal)."""
    return sys.stdin.isatty()


def _placement_by_hand() -> Place:
    """The prompt a person answers on a machine; refused before the machine is opened when no one is at a terminal."""
    from magbot6d.errors import ConfigError
    from magbot6d.experiments import payload as pl

    if not _interactive():
        raise ConfigError(pl.NOBODY_TO_PLACE)
    return pl.placement_prompt()


@experiment_app.command("gear-calibration")
@user_errors
def gear_calibration_command(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    backend: BackendOption = "sim",
    as_json: JsonOut = False,
    plant: PlantOpt = None,
    hardware_like: Annotated[
        bool | None,
        typer.Option(
            "--hardware-like", help="Turn the movers on the hardware-like profile (with play).", show_default=False
        ),
    ] = None,
    approach: Annotated[
        float,
        typer.Option("--approach", min=0.0, max=90.0, help="Pre-travel before the first reading, deg (takes up play)."),
    ] = 20.0,
    progress: ProgressOpt = True,
    plc: PlcOption = None,
    ip: IpOption = None,
    imu: Annotated[
        str | None,
        typer.Option(
            "--imu",
            help="--backend ads: where the tilt comes from: plc (the PLC's IMU symbol, default) or prompt (you "
            "type 'alpha beta' in deg after each step).",
        ),
    ] = None,
    dwell: Annotated[
        float | None, typer.Option("--dwell", min=0.0, max=60.0, help="Dwell after each turn before reading, s (0.5).")
    ] = None,
    quick: Annotated[
        bool | None,
        typer.Option("--quick", help="26 deg steps (6 readings per axis; a smoke test).", show_default=False),
    ] = None,
) -> None:
    """The paper's IMU calibration: turn each mover, read the platform tilt, fit s_a and s_b against the movers'
    measured yaw; the same study in the simulation (its simulated IMU) and with --backend ads on the machine (the
    tilt from the PLC's IMU or typed in)."""
    from contextlib import closing

    from magbot6d.experiments.gear_calibration import OperatorTilt
    from magbot6d.experiments.gear_experiment import DWELL_S, IMU_SOURCES, run_gear_calibration, simulated_backend

    folder = _prepare(out_dir, "gear-calibration", backend, plc, ip)
    _refuse_other_backend(backend, sim_only={"--hardware-like": hardware_like}, machine_only={"--imu": imu})
    if imu is not None and imu not in IMU_SOURCES:
        from magbot6d.errors import ConfigError

        raise ConfigError(f"--imu must be one of {', '.join(IMU_SOURCES)}, got {imu!r}")
    plant_obj = _plant(plant)
    opened = (
        simulated_backend(plant_obj, seed=seed, hardware_like=bool(hardware_like))
        if backend == "sim"
        else _open_machine(backend, plant, plant_obj, plc, ip)
    )
    with closing(opened) as machine:
        result = run_gear_calibration(
            folder,
            OperatorTilt(machine) if imu == "prompt" else machine,
            plant=plant_obj,
            seed=seed,
            hardware_like=bool(hardware_like),
            approach_deg=approach,
            dwell_s=DWELL_S if dwell is None else dwell,
            quick=bool(quick),
            progress=progress,
            backend_name=backend,
            plant_path=plant_path(plant),
        )
    metrics = result.to_json()
    lines = []
    for key, r in (("s_a", result.s_a), ("s_b", result.s_b)):
        ci = r.fit.ratio_ci95
        reference = (
            f"true {r.true:.5f}"
            if r.true is not None
            else f"plant file {r.plant:.5f} ({100.0 * (r.fit.ratio - r.plant) / r.plant:+.2f} %)"
        )
        lines.append(
            f"{key}: fit {r.fit.ratio:.5f} (95 % CI {ci[0]:.5f}-{ci[1]:.5f}), {reference}, R² {r.fit.r_squared:.6f}"
        )
    lines.append(f"to store them: {result.store_command}")
    _emit(metrics, as_json, folder, lines)


_ENTRY = "from magbot6d.cli import main; main()"
"""How ``experiment all`` starts a study in its own process (the installed script's entry point)."""


def _studies() -> list[str]:
    """Every experiment command registered on ``experiment_app`` (this module's and others'), except ``all``."""
    names = []
    for command in experiment_app.registered_commands:
        name = command.name or (command.callback.__name__.replace("_", "-") if command.callback else None)
        if name and name != "all":
            names.append(name)
    return names


def _options() -> dict[str, set[str]]:
    """The option strings each experiment command accepts (so ``all`` passes only what a study knows)."""
    group = typer.main.get_command(experiment_app)
    out: dict[str, set[str]] = {}
    for name, command in getattr(group, "commands", {}).items():
        out[name] = {opt for param in command.params for opt in getattr(param, "opts", [])}
    return out


@experiment_app.command("all")
@user_errors
def all_command(
    out_dir: OutOption = None,
    seed: SeedOption = 0,
    backend: BackendOption = "sim",
    as_json: JsonOut = False,
    plc: PlcOption = None,
    ip: IpOption = None,
) -> None:
    """Run every experiment command (each in its own process) into OUT/<study>/; summary of their metrics.

    With a backend other than sim, studies that cannot run there or that wait for a person (payload placement)
    are skipped, listed with the reason."""
    from magbot6d.experiments.runner import check_backend, machine_skip, resolve_out_dir

    check_backend(backend, "accuracy", plc, ip)  # an unknown backend or a stray --plc fails before anything runs
    folder = resolve_out_dir(out_dir, "all")
    results: dict[str, dict[str, object]] = {}
    skipped: dict[str, str] = {}
    options = _options()
    for name in _studies():
        target = folder / name
        # Not ``-m magbot6d.cli``: run as __main__, the module would not be the one the commands attach to.
        accepted = options[name]
        cmd = [sys.executable, "-c", _ENTRY, "experiment", name, "--out", str(target), "--json"]
        if "--seed" in accepted:
            cmd += ["--seed", str(seed)]
        if backend != "sim":
            refusal = machine_skip(name) if "--backend" in accepted else "has no --backend option (simulation only)"
            if refusal is not None:
                skipped[name] = refusal
                if not as_json:
                    err.print(f"experiment {name}: skipped on --backend {backend}: {refusal}")
                continue
        if "--backend" in accepted:
            cmd += ["--backend", backend]
        for option, value in (("--plc", plc), ("--ip", ip)):
            if value is not None and option in accepted:
                cmd += [option, value]
        if not as_json:
            err.print(f"experiment {name} -> {target}")
        done = subprocess.run(cmd, stdout=subprocess.PIPE, text=True, check=False)
        if done.returncode == 0:
            try:
                results[name] = json.loads(done.stdout.strip().splitlines()[-1])
            except (json.JSONDecodeError, IndexError):
                results[name] = {"error": "no JSON on stdout", "out": str(target)}
        else:
            results[name] = {"error": f"exit code {done.returncode}", "out": str(target)}
    summary: AllSummary = {
        "studies": results,
        "out_dir": str(folder),
        "failed": [n for n, r in results.items() if "error" in r],
    }
    if backend != "sim":
        summary["skipped"] = skipped
    write_json(folder / "metrics.json", summary)
    lines = "\n".join(
        f"- `{n}`: " + (f"failed ({r['error']})" if "error" in r else f"[report]({n}/report.md)")
        for n, r in results.items()
    )
    if skipped:
        lines += "\n" + "\n".join(f"- `{n}`: skipped on --backend {backend} ({why})" for n, why in skipped.items())
    atomic_write_text(folder / "report.md", f"# magbot6d experiment all\n\n{lines}\n")
    if as_json:
        sys.stdout.write(json_text(summary) + "\n")
    else:
        for name, r in results.items():
            out.print(f"{name}: {'failed: ' + str(r['error']) if 'error' in r else 'ok'}")
        for name in skipped:
            out.print(f"{name}: skipped on --backend {backend}")
        out.print(f"report: {folder / 'report.md'}")
    if summary["failed"]:
        raise typer.Exit(1)
