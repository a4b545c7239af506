"""Declared ports and checked wiring for a multi-rate block model of the integrated model.

The paper's dynamic simulation is a Simulink block diagram generated for the chosen array
configuration (Wilhelm et al. 2002, Sect. 3.2, Figs. 3-5): every signal line carries a vector of a
known size (``40`` = beam-characteristics vector ``z`` of size ``3 + N`` for ``N = 37`` Zernike terms,
``80`` = ``z1, z2`` for two arms, ``4{44}`` = the disturbance vector of size ``7 + N`` split into four
groups, ``48`` = 6 DOF of the mirrors M1..M8; paper Sect. 3.2.3). This module declares those signals
as :class:`Port` objects (size, sample rate [Hz], unit) on :class:`Block` objects and checks a
:class:`Model`'s connections before anything is simulated, in the spirit of ``dos-actors``'
``model.check()`` (matching signal type and sampling rate per pair; dos-actors, `docs/methods.md §4`).

Rules enforced by :meth:`Model.check` (all problems are collected into one :class:`WiringError`):

- both ends exist (block and port), the source is an output and the destination an input;
- the signal *width* matches: ``port.size * block.multiplicity`` on both ends (a block of
  multiplicity ``k`` stands for ``k`` identical copies whose signals are stacked on one line);
- if both ends declare groups (the paper's ``4{44}``), the group sizes match;
- the rates match within a relative tolerance :data:`RATE_RTOL`; otherwise a
  :func:`rate_transition` block must sit in between;
- the units match exactly after whitespace normalisation (``"1"`` = dimensionless);
- every input is driven exactly once, except inputs declared ``optional`` (which may be unconnected);
- ``rate_transition`` and ``sum`` blocks are internally consistent.

Endpoints are written ``"block.port"``; a block name may itself contain dots (``"arm0.tt_sensor.y"`` is
port ``y`` of block ``arm0.tt_sensor``), port names may not.
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any, NamedTuple

__all__ = [
    "BLOCK_KINDS",
    "RATE_METHODS",
    "RATE_RTOL",
    "Block",
    "Connection",
    "Model",
    "Port",
    "WiringError",
    "format_rate",
    "normalise_unit",
    "rate_ratio",
    "rate_transition",
]

BLOCK_KINDS = (
    "plant",
    "sensor",
    "controller",
    "actuator",
    "optics",
    "disturbance",
    "rate_transition",
    "sum",
    "output",
)
"""Allowed :attr:`Block.kind` values (they select the box colour in the drawn diagram)."""

RATE_METHODS = ("zoh", "average", "decimate")
"""``zoh``: slow -> fast hold; ``average``: fast -> slow integrate-and-dump (boxcar mean over the slow
period); ``decimate``: fast -> slow, keep every m-th sample."""

RATE_RTOL = 1e-9
"""Relative tolerance for comparing two rates [dimensionless] (brief of issue 6; assumption)."""


class WiringError(ValueError):
    """A block, port or connection of a :class:`Model` is inconsistent.

    ``problems`` holds one line per problem (the message lists them all).
    """

    def __init__(self, message: str, problems: list[str] | None = None):
        super().__init__(message)
        self.problems = list(problems) if problems is not None else [message]


def normalise_unit(unit: str) -> str:
    """Unit string with runs of whitespace collapsed to one space and the ends stripped."""
    return " ".join(str(unit).split())


def format_rate(rate_hz: float) -> str:
    """``4000.0`` -> ``"4000 Hz"`` (up to 10 significant digits)."""
    return f"{float(rate_hz):.10g} Hz"


def _rates_equal(a_hz: float, b_hz: float) -> bool:
    return math.isclose(float(a_hz), float(b_hz), rel_tol=RATE_RTOL, abs_tol=0.0)


def rate_ratio(fast_hz: float, slow_hz: float) -> int | None:
    """Integer ``m = fast_hz / slow_hz`` if it is a positive integer within :data:`RATE_RTOL`, else ``None``."""
    ratio = float(fast_hz) / float(slow_hz)
    m = int(round(ratio))
    if m < 1 or abs(ratio - m) > RATE_RTOL * max(1.0, ratio):
        return None
    return m


def _check_port_name(what: str, name: Any) -> None:
    if not isinstance(name, str) or not name or "." in name or any(c.isspace() for c in name):
        raise WiringError(f"{what} must be a non-empty string without dots or whitespace, got {name!r}")


@dataclass(frozen=True)
class Port:
    """One signal: a vector of ``size`` samples at ``rate_hz``, in ``unit``.

    Parameters
    ----------
    name : str
        Port name, unique within its block; no dots or whitespace.
    size : int
        Number of vector elements per sample (per copy when the block's multiplicity > 1), > 0.
    rate_hz : float
        Sample rate [Hz], positive and finite.
    unit : str
        Unit of every element, compared as an exact string after whitespace normalisation
        (``"m"``, ``"rad"``, ``"N"``, ``"1"`` for dimensionless, ``"mixed"`` for a stacked vector of
        several quantities).
    label : str, optional
        Human label for the diagram, e.g. ``"z (3+N)"``.
    optional : bool, optional
        Input only: may be left unconnected (default ``False``: required).
    groups : tuple of int, optional
        Sizes of the sub-vectors a bus is divided into (the paper's ``4{44}``: ``(4, 3, 3, 34)``,
        Sect. 3.2.3); must sum to ``size``. Empty (default): no group structure declared.
    """

    name: str
    size: int
    rate_hz: float
    unit: str
    label: str = ""
    optional: bool = False
    groups: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        _check_port_name("Port name", self.name)
        size = self.size
        if isinstance(size, bool) or not hasattr(size, "__index__"):
            raise WiringError(f"Port {self.name!r}: size must be a positive integer, got {size!r}")
        size = int(size.__index__())
        if size < 1:
            raise WiringError(f"Port {self.name!r}: size must be a positive integer, got {self.size!r}")
        object.__setattr__(self, "size", size)
        try:
            rate = float(self.rate_hz)
        except (TypeError, ValueError):
            rate = float("nan")
        if isinstance(self.rate_hz, bool) or not (math.isfinite(rate) and rate > 0.0):
            raise WiringError(
                f"Port {self.name!r}: rate_hz must be a positive finite number [Hz], got {self.rate_hz!r}"
            )
        object.__setattr__(self, "rate_hz", rate)
        if not isinstance(self.unit, str) or not normalise_unit(self.unit):
            raise WiringError(
                f"Port {self.name!r}: unit must be a non-empty string (use '1' for dimensionless), got {self.unit!r}"
            )
        object.__setattr__(self, "unit", normalise_unit(self.unit))
        if not isinstance(self.label, str):
            raise WiringError(f"Port {self.name!r}: label must be a string, got {self.label!r}")
        object.__setattr__(self, "optional", bool(self.optional))
        groups = tuple(self.groups)
        for g in groups:
            if isinstance(g, bool) or not hasattr(g, "__index__") or int(g.__index__()) < 1:
                raise WiringError(f"Port {self.name!r}: groups must be positive integers, got {self.groups!r}")
        groups = tuple(int(g.__index__()) for g in groups)
        if groups and sum(groups) != size:
            raise WiringError(
                f"Port {self.name!r}: groups {groups!r} sum to {sum(groups)}, expected the port size {size}"
            )
        object.__setattr__(self, "groups", groups)

    def describe(self, multiplicity: int = 1) -> str:
        """``"[2 @ 1000 Hz, rad]"``; ``"[4x2 @ ...]"`` for multiplicity 4; ``"[4{44} @ ...]"`` for groups."""
        size = f"{len(self.groups)}{{{self.size}}}" if self.groups else str(self.size)
        if multiplicity > 1:
            size = f"{multiplicity}x{size}"
        return f"[{size} @ {format_rate(self.rate_hz)}, {self.unit}]"

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (rate in Hz)."""
        return {
            "name": self.name,
            "size": self.size,
            "rate_hz": self.rate_hz,
            "unit": self.unit,
            "label": self.label,
            "optional": self.optional,
            "groups": list(self.groups),
        }


@dataclass
class Block:
    """A block of the model with declared input and output ports.

    Parameters
    ----------
    name : str
        Unique block name; may contain dots (``"arm0.tt_sensor"``), no whitespace.
    kind : str
        One of :data:`BLOCK_KINDS`.
    inputs, outputs : dict of str to Port
        Ports keyed by their name (``inputs["u"].name == "u"``); a name is used on one side only.
    group : str, optional
        Subsystem the block belongs to (``"arm0"``), drawn as a dashed frame.
    multiplicity : int, optional
        Number of identical copies the block stands for (>= 1); each port's size is per copy.
    params : dict, optional
        JSON-able parameters for the simulator and provenance (``rate_transition`` stores its method
        and factor here).
    """

    name: str
    kind: str
    inputs: dict[str, Port] = field(default_factory=dict)
    outputs: dict[str, Port] = field(default_factory=dict)
    group: str = ""
    multiplicity: int = 1
    params: dict[str, Any] = field(default_factory=dict)

    def __post_init__(self) -> None:
        if not isinstance(self.name, str) or not self.name or any(c.isspace() for c in self.name):
            raise WiringError(f"Block name must be a non-empty string without whitespace, got {self.name!r}")
        if self.name.startswith(".") or self.name.endswith("."):
            raise WiringError(f"Block name must not start or end with a dot, got {self.name!r}")
        if self.kind not in BLOCK_KINDS:
            raise WiringError(f"Block {self.name!r}: kind must be one of {BLOCK_KINDS}, got {self.kind!r}")
        for side in ("inputs", "outputs"):
            ports = getattr(self, side)
            if not isinstance(ports, dict):
                raise WiringError(f"Block {self.name!r}: {side} must be a dict of name -> Port, got {ports!r}")
            for key, port in ports.items():
                if not isinstance(port, Port):
                    raise WiringError(f"Block {self.name!r}: {side}[{key!r}] must be a Port, got {port!r}")
                if key != port.name:
                    raise WiringError(
                        f"Block {self.name!r}: {side} key {key!r} differs from the port's name {port.name!r}"
                    )
        both = sorted(set(self.inputs) & set(self.outputs))
        if both:
            raise WiringError(f"Block {self.name!r}: port names {both} are used as both input and output")
        if not isinstance(self.group, str):
            raise WiringError(f"Block {self.name!r}: group must be a string, got {self.group!r}")
        m = self.multiplicity
        if isinstance(m, bool) or not hasattr(m, "__index__") or int(m.__index__()) < 1:
            raise WiringError(f"Block {self.name!r}: multiplicity must be an integer >= 1, got {m!r}")
        self.multiplicity = int(m.__index__())
        if not isinstance(self.params, dict):
            raise WiringError(f"Block {self.name!r}: params must be a dict, got {self.params!r}")

    def port(self, name: str) -> Port:
        """The input or output port ``name``; ``KeyError`` if absent."""
        if name in self.inputs:
            return self.inputs[name]
        return self.outputs[name]

    def to_dict(self) -> dict[str, Any]:
        """JSON-able description (ports in declaration order)."""
        return {
            "name": self.name,
            "kind": self.kind,
            "group": self.group,
            "multiplicity": self.multiplicity,
            "params": dict(self.params),
            "inputs": [p.to_dict() for p in self.inputs.values()],
            "outputs": [p.to_dict() for p in self.outputs.values()],
        }


def _rate_transition_problem(method: Any, from_rate_hz: float, to_rate_hz: float) -> tuple[str | None, int]:
    """(problem or None, factor m >= 1) for a rate transition."""
    if method not in RATE_METHODS:
        return f"method must be one of {RATE_METHODS}, got {method!r}", 1
    fast, slow = max(from_rate_hz, to_rate_hz), min(from_rate_hz, to_rate_hz)
    m = rate_ratio(fast, slow)
    if m is None:
        return (
            f"rates must be integer multiples of each other, got from_rate_hz={from_rate_hz!r} and "
            f"to_rate_hz={to_rate_hz!r} (ratio {fast / slow!r})"
        ), 1
    if m > 1:
        upsampling = to_rate_hz > from_rate_hz
        if method == "zoh" and not upsampling:
            return (
                f"method 'zoh' holds a slow signal at a faster rate, but from_rate_hz={from_rate_hz!r} > "
                f"to_rate_hz={to_rate_hz!r}; use 'average' or 'decimate'"
            ), m
        if method in ("average", "decimate") and upsampling:
            return (
                f"method {method!r} reduces the rate, but from_rate_hz={from_rate_hz!r} < "
                f"to_rate_hz={to_rate_hz!r}; use 'zoh'"
            ), m
    return None, m


def rate_transition(
    name: str,
    *,
    size: int,
    unit: str,
    from_rate_hz: float,
    to_rate_hz: float,
    method: str,
    group: str = "",
    multiplicity: int = 1,
    label: str = "",
) -> Block:
    """Rate-transition block from ``from_rate_hz`` to ``to_rate_hz`` (input ``u``, output ``y``).

    Parameters
    ----------
    name : str
        Block name.
    size : int
        Signal size (same on both sides).
    unit : str
        Signal unit (same on both sides).
    from_rate_hz, to_rate_hz : float
        Input and output sample rates [Hz]; one must be an integer multiple ``m`` of the other
        (relative tolerance :data:`RATE_RTOL`).
    method : {"zoh", "average", "decimate"}
        ``"zoh"``: slow -> fast, each slow sample is held for ``m`` fast samples; ``"average"``:
        fast -> slow, integrate-and-dump (mean of the ``m`` fast samples of each slow period, the FSU
        and tip/tilt sensor model of ``imod.control``); ``"decimate"``: fast -> slow, every ``m``-th
        sample. Equal rates (``m = 1``) are accepted with any method.
    group, multiplicity, label
        As for :class:`Block` / :class:`Port`.

    Returns
    -------
    Block
        ``kind="rate_transition"``, ``params = {"method", "factor", "from_rate_hz", "to_rate_hz"}``.

    Raises
    ------
    WiringError
        Non-integer rate ratio (e.g. 4000 Hz -> 1500 Hz), unknown method, or a method used in the
        wrong direction (``zoh`` to a slower rate, ``average``/``decimate`` to a faster one).
    """
    inp = Port("u", size, from_rate_hz, unit, label=label)
    out = Port("y", size, to_rate_hz, unit, label=label)
    problem, m = _rate_transition_problem(method, inp.rate_hz, out.rate_hz)
    if problem is not None:
        raise WiringError(f"rate_transition {name!r}: {problem}")
    return Block(
        name=name,
        kind="rate_transition",
        inputs={"u": inp},
        outputs={"y": out},
        group=group,
        multiplicity=multiplicity,
        params={"method": method, "factor": m, "from_rate_hz": inp.rate_hz, "to_rate_hz": out.rate_hz},
    )


class Connection(NamedTuple):
    """One signal line: ``src`` (an output, ``"block.port"``) drives ``dst`` (an input)."""

    src: str
    dst: str


def _split_endpoint(endpoint: str) -> tuple[str, str] | None:
    if not isinstance(endpoint, str) or "." not in endpoint:
        return None
    block, port = endpoint.rsplit(".", 1)
    if not block or not port:
        return None
    return block, port


class Model:
    """A set of blocks and the connections between their ports.

    Parameters
    ----------
    name : str, optional
        Model name, used in error messages and :meth:`to_dict`.
    """

    def __init__(self, name: str = "model") -> None:
        self.name = str(name)
        self._blocks: dict[str, Block] = {}
        self._connections: list[Connection] = []

    # -- building -------------------------------------------------------------------------------
    def add(self, block: Block) -> Block:
        """Add ``block`` and return it; a second block of the same name raises :class:`WiringError`."""
        if not isinstance(block, Block):
            raise WiringError(f"Model.add expects a Block, got {block!r}")
        if block.name in self._blocks:
            raise WiringError(f"model {self.name!r}: duplicate block name {block.name!r}")
        self._blocks[block.name] = block
        return block

    def connect(self, src: str, dst: str) -> None:
        """Connect output ``src`` to input ``dst`` (``"block.port"`` strings).

        Only the string form is checked here (blocks may be added later); everything else is reported
        by :meth:`check`.
        """
        for arg, value in (("src", src), ("dst", dst)):
            if _split_endpoint(value) is None:
                raise WiringError(f"Model.connect: {arg} must be a 'block.port' string, got {value!r}")
        self._connections.append(Connection(src, dst))

    # -- views ----------------------------------------------------------------------------------
    @property
    def blocks(self) -> MappingProxyType:
        """Read-only mapping block name -> :class:`Block`, in insertion order."""
        return MappingProxyType(self._blocks)

    @property
    def connections(self) -> tuple[Connection, ...]:
        """All connections, in the order they were made."""
        return tuple(self._connections)

    def resolve(self, endpoint: str) -> tuple[Block, Port]:
        """(block, port) for ``"block.port"``; ``KeyError`` naming the endpoint if either is unknown."""
        parts = _split_endpoint(endpoint)
        if parts is None or parts[0] not in self._blocks:
            raise KeyError(f"unknown block in endpoint {endpoint!r}")
        block = self._blocks[parts[0]]
        try:
            return block, block.port(parts[1])
        except KeyError:
            raise KeyError(f"unknown port in endpoint {endpoint!r}") from None

    def driver(self, dst: str) -> str | None:
        """The source endpoint driving input ``dst`` (the first one if driven twice), or ``None``."""
        for c in self._connections:
            if c.dst == dst:
                return c.src
        return None

    def groups(self) -> dict[str, list[str]]:
        """Group name -> block names in insertion order (ungrouped blocks under ``""``)."""
        out: dict[str, list[str]] = {}
        for b in self._blocks.values():
            out.setdefault(b.group, []).append(b.name)
        return out

    # -- checking -------------------------------------------------------------------------------
    def _end(self, endpoint: str, direction: str) -> tuple[Block | None, Port | None, str | None]:
        """Resolve one end; ``direction`` is ``"outputs"`` (source) or ``"inputs"`` (destination)."""
        parts = _split_endpoint(endpoint)
        if parts is None:
            return None, None, f"{endpoint!r} is not a 'block.port' string"
        bname, pname = parts
        block = self._blocks.get(bname)
        if block is None:
            return None, None, f"unknown block {bname!r} in {endpoint}"
        ports = getattr(block, direction)
        if pname in ports:
            return block, ports[pname], None
        other = "inputs" if direction == "outputs" else "outputs"
        role = "source" if direction == "outputs" else "destination"
        if pname in getattr(block, other):
            return block, None, f"{endpoint} is an {other[:-1]}, but the {role} must be an {direction[:-1]}"
        names = ", ".join(ports) or "none"
        return block, None, f"unknown port {pname!r} of block {bname!r} in {endpoint} ({direction}: {names})"

    @staticmethod
    def _fmt(endpoint: str, block: Block | None, port: Port | None) -> str:
        if block is None or port is None:
            return endpoint
        return f"{endpoint} {port.describe(block.multiplicity)}"

    def problems(self) -> list[str]:
        """Every wiring problem as one line each (empty list: the model is consistent)."""
        out: list[str] = []
        for b in self._blocks.values():
            out.extend(self._block_problems(b))
        drivers: dict[str, list[str]] = {}
        for c in self._connections:
            sb, sp, s_err = self._end(c.src, "outputs")
            db, dp, d_err = self._end(c.dst, "inputs")
            head = f"{self._fmt(c.src, sb, sp)} -> {self._fmt(c.dst, db, dp)}"
            errs = [e for e in (s_err, d_err) if e]
            if dp is not None:
                drivers.setdefault(c.dst, []).append(c.src)
            if errs:
                out.append(f"{head}: " + "; ".join(errs))
                continue
            mism = []
            s_width, d_width = sp.size * sb.multiplicity, dp.size * db.multiplicity
            if s_width != d_width:
                mism.append(f"size mismatch ({s_width} vs {d_width} elements)")
            elif sp.groups and dp.groups and sp.groups != dp.groups:
                mism.append(f"group mismatch ({list(sp.groups)} vs {list(dp.groups)})")
            if not _rates_equal(sp.rate_hz, dp.rate_hz):
                mism.append(
                    f"rate mismatch ({format_rate(sp.rate_hz)} vs {format_rate(dp.rate_hz)}; "
                    "insert a rate_transition)"
                )
            if sp.unit != dp.unit:
                mism.append(f"unit mismatch ({sp.unit!r} vs {dp.unit!r})")
            if mism:
                out.append(f"{head}: " + "; ".join(mism))
        for dst, srcs in drivers.items():
            if len(srcs) > 1:
                lines = " and ".join(f"{s} -> {dst}" for s in srcs)
                out.append(f"{lines}: input {dst} driven {len(srcs)} times")
        for b in self._blocks.values():
            for p in b.inputs.values():
                endpoint = f"{b.name}.{p.name}"
                if endpoint not in drivers and not p.optional:
                    out.append(f"(no source) -> {self._fmt(endpoint, b, p)}: required input not connected")
        return out

    @staticmethod
    def _block_problems(b: Block) -> list[str]:
        out: list[str] = []
        if b.kind == "rate_transition":
            if len(b.inputs) != 1 or len(b.outputs) != 1:
                return [f"block {b.name}: a rate_transition needs exactly one input and one output"]
            (ip,), (op,) = b.inputs.values(), b.outputs.values()
            if ip.size != op.size or ip.unit != op.unit:
                out.append(
                    f"block {b.name}: rate_transition input {ip.describe()} and output {op.describe()} "
                    "must have the same size and unit"
                )
            problem, m = _rate_transition_problem(b.params.get("method"), ip.rate_hz, op.rate_hz)
            if problem is not None:
                out.append(f"block {b.name}: {problem}")
            elif b.params.get("factor", m) != m:
                out.append(f"block {b.name}: params factor {b.params.get('factor')!r} != rate ratio {m}")
        elif b.kind == "sum":
            ports = list(b.inputs.values()) + list(b.outputs.values())
            if ports:
                ref = ports[0]
                bad = [p for p in ports if (p.size, p.unit) != (ref.size, ref.unit)
                       or not _rates_equal(p.rate_hz, ref.rate_hz)]
                if bad:
                    desc = ", ".join(f"{b.name}.{p.name} {p.describe()}" for p in ports)
                    out.append(f"block {b.name}: all ports of a sum must agree in size, rate and unit: {desc}")
        return out

    def check(self) -> None:
        """Raise :class:`WiringError` listing every problem (see the module docstring); else return."""
        probs = self.problems()
        if probs:
            msg = f"model {self.name!r} has {len(probs)} wiring problem(s):\n" + "\n".join(f"  - {p}" for p in probs)
            raise WiringError(msg, probs)

    # -- provenance -----------------------------------------------------------------------------
    def to_dict(self) -> dict[str, Any]:
        """JSON-able description: name, blocks (with ports), connections as ``[src, dst]`` pairs."""
        d = {
            "name": self.name,
            "blocks": [b.to_dict() for b in self._blocks.values()],
            "connections": [[c.src, c.dst] for c in self._connections],
        }
        try:
            json.dumps(d, allow_nan=False)
        except (TypeError, ValueError) as exc:
            raise WiringError(f"model {self.name!r}: to_dict is not JSON-able (check block params): {exc}") from exc
        return d
