"""Perturbations: what real robots add to the simulator contract (issue 23), as run options.

| option | field | what happens |
|---|---|---|
| ``--slip P`` | ``slip`` | a chosen move fails (the agent stays) with probability ``P`` |
| ``--sensor-miss P`` | ``sensor_miss`` | each observed cell holding an agent is read as empty with probability ``P`` |
| ``--sensor-ghost P`` | ``sensor_ghost`` | each observed empty cell is read as holding an agent with probability ``P`` |
| ``--wall-miss P`` | ``wall_miss`` | each observed blocked cell is read as empty with probability ``P`` (walls are read correctly otherwise) |
| ``--activation P`` | ``activation`` | each step each agent acts with probability ``P``, and otherwise waits |
| ``--stall P,D`` | ``stall``, ``stall_steps`` | with probability ``P`` per step an agent freezes for ``D`` steps (still seen by the others) |

The sensor errors strike each of the 8 cells independently, per agent and step. All are
off by default (``Perturbations()``: no random draw is added, so every seeded run is the
unperturbed one, bit for bit). A perturbation belongs to the task (``Task.perturbations``:
its transition and observation noise), and every entry point that takes a task takes it
from there; the kernels take its kernel form (``kernel()``, a ``kernels.rules.
Perturbations``) as an argument of its own or in ``kernels.rules.Training``; the draws and
their order are in ``kernels.simulator``'s module docstring, the twin in
``shapeform.reference``.

Saved forms: ``as_dict`` (the fields, for ``config.json`` and summaries), ``spec`` (one
line, ``slip=0.2,sensor_miss=0.1``, only the fields that are on; the policy file's
``perturbations`` field), both read back by ``from_dict`` and ``from_spec``, which refuse
a bad value in one line (``ShapeformError``).
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass
from typing import Any

from shapeform import schema
from shapeform.errors import ShapeformError
from shapeform.kernels.rules import Perturbations as KernelPerturbations
from shapeform.kernels.rules import perturbations as kernel_perturbations

FLAGS = {"slip": "--slip", "sensor_miss": "--sensor-miss", "sensor_ghost": "--sensor-ghost",
         "wall_miss": "--wall-miss", "activation": "--activation", "stall": "--stall"}
"""Each probability's command-line flag (``stall_steps`` rides on ``--stall P,D``)."""
HELP = {
    "slip": "probability that a chosen move fails, the agent staying (0: off)",
    "sensor_miss": "probability that an observed cell holding an agent is read as empty, each "
                   "of the 8 cells per agent and step (0: off)",
    "sensor_ghost": "probability that an observed empty cell is read as holding an agent, "
                    "each of the 8 cells per agent and step (0: off)",
    "wall_miss": "probability that an observed blocked cell is read as empty (0: walls are "
                 "read correctly)",
    "activation": "probability that an agent acts at a step, else it waits (1: all act, "
                  "synchronously)",
    "stall": "P,D: with probability P per step an agent freezes for D steps, still seen by "
             "the others (off: none)",
}


@dataclass(frozen=True)
class Perturbations:
    """A run's perturbations (see the module docstring); checked on construction."""

    slip: float = 0.0
    sensor_miss: float = 0.0
    sensor_ghost: float = 0.0
    wall_miss: float = 0.0
    activation: float = 1.0
    stall: float = 0.0
    stall_steps: int = 1

    def __post_init__(self) -> None:
        for name in ("slip", "sensor_miss", "sensor_ghost", "wall_miss", "activation", "stall"):
            value = schema.real(getattr(self, name), FLAGS[name], "", 0.0, 1.0)
            object.__setattr__(self, name, value)
        steps = schema.whole(self.stall_steps, "--stall", "D", lo=1, hi=2**31)
        object.__setattr__(self, "stall_steps", steps)

    @property
    def off(self) -> bool:
        """No perturbation at all (the contract's run)."""
        return self.kernel() == kernel_perturbations()

    def kernel(self) -> KernelPerturbations:
        """The value the kernels take (``kernels.rules.Perturbations``)."""
        return kernel_perturbations(self.slip, self.sensor_miss, self.sensor_ghost,
                                    self.wall_miss, self.activation, self.stall,
                                    self.stall_steps if self.stall > 0.0 else 1)

    def as_dict(self) -> dict[str, Any]:
        return dataclasses.asdict(self)

    def changes(self) -> dict[str, Any]:
        """The fields that differ from off, in declaration order."""
        off = Perturbations()
        return {k: v for k, v in self.as_dict().items() if v != getattr(off, k)}

    def spec(self) -> str:
        """One line, ``name=value`` for each field that is on ('' when off)."""
        return ",".join(f"{k}={v!r}" for k, v in self.changes().items())

    def label(self) -> str:
        """For people: ``slip 0.2, sensor-miss 0.1, stall 0.05,3`` (or ``none``)."""
        parts = []
        for key, value in self.changes().items():
            if key == "stall_steps":
                continue
            text = f"{value:g},{self.stall_steps}" if key == "stall" else f"{value:g}"
            parts.append(f"{FLAGS[key][2:]} {text}")
        return ", ".join(parts) if parts else "none"

    @classmethod
    def from_dict(cls, data: Any, source: str = "perturbations") -> Perturbations:
        """From ``as_dict``'s form (missing fields off; unknown ones refused)."""
        data = schema.table(data, source, "perturbations")
        names = {f.name for f in dataclasses.fields(cls)}
        unknown = sorted(set(data) - names)
        if unknown:
            raise ShapeformError(f"{source}: unknown perturbations {unknown}")
        try:
            return cls(**data)
        except ShapeformError as exc:
            raise ShapeformError(f"{source}: {exc}") from None

    @classmethod
    def from_spec(cls, text: str, source: str = "perturbations") -> Perturbations:
        """From ``spec``'s form ('' is off)."""
        data: dict[str, str] = {}
        for part in filter(None, (p.strip() for p in text.split(","))):
            key, sep, value = part.partition("=")
            if not sep:
                raise ShapeformError(f"{source}: {part!r} is not name=value")
            data[key.strip()] = value.strip()
        return cls.from_dict(data, source)


OFF = Perturbations()
"""No perturbation: the contract's run (every default)."""


def _option(default: Any, help: str) -> Any:
    """A field of ``PerturbationSettings`` with the metadata ``learn.config`` reads off
    every leaf of a ``TrainConfig`` (its help; its flag is its name)."""
    return dataclasses.field(default=default, metadata={"help": help, "flag": "",
                                                        "aliases": (), "choices": None})


@dataclass(frozen=True)
class PerturbationSettings:
    """The perturbations as a training run's options: ``TrainConfig.perturbations`` (the
    ``perturbations`` table of ``config.json``; a file without it trained without any), its
    fields ``shapeform train``'s flags (``--stall`` as ``P,D`` text). Checked on
    construction; ``value()`` is the ``Perturbations``."""

    slip: float = _option(0.0, HELP["slip"])
    sensor_miss: float = _option(0.0, HELP["sensor_miss"])
    sensor_ghost: float = _option(0.0, HELP["sensor_ghost"])
    wall_miss: float = _option(0.0, HELP["wall_miss"])
    activation: float = _option(1.0, HELP["activation"])
    stall: str = _option("", HELP["stall"])

    def __post_init__(self) -> None:
        self.value()

    def value(self) -> Perturbations:
        return from_options(self.slip, self.sensor_miss, self.sensor_ghost, self.wall_miss,
                            self.activation, self.stall)


def parse_stall(text: str) -> tuple[float, int]:
    """``--stall P,D`` as ``(P, D)``; '' is off, ``(0.0, 1)``."""
    if not text.strip():
        return 0.0, 1
    parts = text.split(",")
    if len(parts) != 2:
        raise ShapeformError(f"--stall {text!r}: give P,D (a probability and a number of "
                             "steps, e.g. 0.05,3)")
    p = schema.real(parts[0], "--stall", "P", 0.0, 1.0)
    d = schema.whole(parts[1].strip(), "--stall", "D", lo=1, hi=2**31)
    return p, d


def from_options(slip: Any = 0.0, sensor_miss: Any = 0.0, sensor_ghost: Any = 0.0,
                 wall_miss: Any = 0.0, activation: Any = 1.0, stall: str = "") -> Perturbations:
    """The perturbations of the run options (``--stall`` as its ``P,D`` text)."""
    p, d = parse_stall(stall)
    return Perturbations(slip, sensor_miss, sensor_ghost, wall_miss, activation, p, d)


def as_perturbations(value: Any, source: str = "perturbations") -> Perturbations:
    """A library argument as ``Perturbations``: one already, ``None`` (off), a mapping of
    ``as_dict``'s fields or ``spec``'s text."""
    if value is None:
        return OFF
    if isinstance(value, Perturbations):
        return value
    if isinstance(value, str):
        return Perturbations.from_spec(value, source)
    return Perturbations.from_dict(value, source)
