"""Open a backend by name, as the CLI's ``--backend sim|ads --plc AMS_NET_ID --ip ADDRESS`` asks for.

``sim`` builds a fresh :class:`~magbot6d.sim.Simulation` of the plant, reset to the motion's start pose;
``ads`` connects to a real TwinCAT/XPlanar machine (the ``hardware`` extra, pyads). With ``cell=`` a whole
:class:`~magbot6d.cell.Cell` is opened (K movers, M MagBots, free movers with products:
:class:`~magbot6d.backends.sim_cell.CellSimBackend`; on ``ads`` the PLC's mover count must be the cell's); the
paper's cell of one MagBot on two movers (the default) opens exactly as without it. Both come back as a
:class:`~magbot6d.backends.base.Backend` that must be closed (use it in a ``with contextlib.closing(...)``).
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import TYPE_CHECKING

from numpy.typing import ArrayLike

from magbot6d.backends.base import Backend
from magbot6d.cell.model import Cell
from magbot6d.errors import ConfigError
from magbot6d.geometry import LAB_PLANT, Plant

if TYPE_CHECKING:  # pragma: no cover
    from magbot6d.sim.free_movers import Product

BACKEND_NAMES = ("sim", "ads")
"""Backends that can be opened by name."""


def check_machine_address(plc: str | None, ip: str | None) -> None:
    """Refuse a malformed ``--plc`` (AMS net id) or ``--ip`` (address[:port]) before anything connects."""
    from magbot6d.backends.ads_config import check_address, check_net_id

    if plc is not None:
        check_net_id(plc, "--plc")
    if ip is not None:
        check_address(ip, "--ip")


def open_backend(
    name: str,
    *,
    plant: Plant = LAB_PLANT,
    plant_path: str | Path | None = None,
    start_pose: Sequence[float] | None = None,
    cycle_period: float = 0.001,
    seed: int = 0,
    param_set: int = 1,
    perturbation: float = 0.0,
    wrench_feedforward: bool = True,
    plc: str | None = None,
    ip: str | None = None,
    cell: Cell | None = None,
    start_movers: ArrayLike | None = None,
    products: Mapping[int, Product] | None = None,
) -> Backend:
    """The backend called ``name`` for ``plant``.

    Args:
        name: ``sim`` or ``ads``.
        plant: the plant (its geometry drives the IK and the guard).
        plant_path: the plant TOML the plant came from; ``ads`` reads its ``[ads]`` table (None: defaults).
        start_pose: platform pose the simulation starts at (a motion's first pose); ignored by ``ads``.
        cycle_period: seconds per setpoint; the simulation steps at this period.
        seed: simulation seed.
        param_set: alpha/beta control parameter set of the simulation (paper Sec. VII-C).
        perturbation: the simulation's random mover velocity kick after each reset, m/s (std; ignored by ``ads``).
        wrench_feedforward: the simulation feeds the MagBot's inverse dynamics forward
            (:class:`~magbot6d.backends.sim.SimBackend`; ``ads`` takes it from the plant TOML's ``[ads]``).
        plc: AMS net id of the PLC (``ads``; None: the plant TOML's ``[ads] ams_net_id``).
        ip: the PLC's address, optionally ``ip:port`` (``ads``).
        cell: the cell to drive (None: one MagBot on two movers of ``plant``); its plant replaces ``plant``.
        start_movers: (K, 6) or (K, 3) mover start poses of a cell (``sim``; the MagBots start at their movers'
            forward kinematics); required for a cell other than the paper's.
        products: mover index -> :class:`~magbot6d.sim.free_movers.Product` on a cell's free movers (``sim``).
    """
    if cell is not None:
        plant = cell.plant
    single = cell is None or (cell.movers == 2 and cell.magbots == ((0, 1),) and not products)
    if name == "sim":
        if plc is not None or ip is not None:
            raise ConfigError("--plc and --ip address a real machine; drop them or use --backend ads")
        if not single or start_movers is not None:
            assert cell is not None
            if start_movers is None:
                raise ConfigError(
                    f"a cell of {cell.movers} movers and {cell.magbot_count} MagBots needs its movers' start poses "
                    "(start_movers, (K, 6) or (K, 3))"
                )
            from magbot6d.backends.sim_cell import open_cell_sim

            return open_cell_sim(
                cell,
                start_movers,
                products,
                cycle_period=cycle_period,
                seed=seed,
                param_set=param_set,
                perturbation=perturbation,
                wrench_feedforward=wrench_feedforward,
            )
        from magbot6d.backends.sim import SimBackend
        from magbot6d.sim import Simulation

        simulation = Simulation(plant, param_set=param_set, seed=seed, timestep=cycle_period, perturbation=perturbation)
        simulation.reset(None if start_pose is None else tuple(start_pose))
        return SimBackend(simulation, cycle_period=cycle_period, wrench_feedforward=wrench_feedforward)
    if name == "ads":
        check_machine_address(plc, ip)  # before anything connects
        try:
            from magbot6d.backends.ads import open_ads_backend
        except ImportError as exc:  # pragma: no cover - depends on the installed extras
            raise ConfigError(
                f"--backend ads needs the hardware extra (pyads): pip install 'magbot6d[hardware]' ({exc})"
            ) from None
        if products:
            raise ConfigError("products are placed by hand on a machine; products= is for --backend sim")
        return open_ads_backend(
            plc,
            ip,
            plant=plant,
            plant_path=None if plant_path is None else str(plant_path),
            movers=2 if cell is None else cell.movers,
            cell=None if single else cell,
        )
    raise ConfigError(f"unknown backend {name!r}; choose one of {', '.join(BACKEND_NAMES)}")
