"""N-mode affine hybrid controllers as data (``[controller] law = "affine"``).

Each mode ``q`` applies, from the *measured* ``x1`` [mm], ``x2`` [mm/s], ``fc`` [N]::

    u = a*x1 + b*x2 + c*fc + d                       [N]

and each guard jumps from its mode to another one when::

    w1*x1 + w2*x2 + w3*fc + w0 >= 0                  (> 0 if strict)

the guards of a mode tried in file order (the first that holds wins). In a contact cell
``fc = ke*x1 + be*x2`` (0 in free flight), so every mode flows in closed form and every guard
is linear in the state there: the exact simulator (``events.simulate_exact``) locates them as
it locates the built-in laws' thresholds, through the same code (``Guard.coefficients``).
On the sampled loop (noise, the arm) ``settle`` applies the jumps at each sampling instant.

Schema (TOML; missing coefficients are 0)::

    [controller]
    law = "affine"
    fd = 5.0                                           # N, the force the metrics judge against
    [[controller.mode]]
    name = "position"
    u = { x1 = -2.0, x2 = -0.5, const = 3.1685 }
    [[controller.mode]]
    name = "force"
    u = { fc = -39.036, const = 200.18 }
    [[controller.guard]]
    from = "position"
    to = "force"
    when = { fc = 1.0, const = -1.9803 }               # fc - 1.9803 >= 0
    strict = false                                     # default false

The built-in laws are instances of this one mechanism: ``control.HybridHysteresis``,
``Discontinuous`` and ``Threshold`` build their ``AffineController`` (``.machine``, modes
"position", "force", each threshold ``Guard`` as the ``AffineGuard`` of its coefficients)
and delegate every method to it; :func:`from_switched` returns it. ``Measurement`` and
``Affine`` live here (``control`` re-exports them) so that this module imports no law.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from ..errors import ScenarioError, suggest

_U_KEYS = ("x1", "x2", "fc", "const")
_MODE_KEYS = ("name", "u")
_GUARD_KEYS = ("from", "to", "when", "strict")
MAX_MODES = 64


@dataclass(frozen=True, slots=True)
class Measurement:
    """What the controller sees: x1 [mm], x2 [mm/s], fc [N] (possibly noisy)."""

    x1: float
    x2: float
    fc: float


@dataclass(frozen=True, slots=True)
class Affine:
    """``u = kx1*x1 + kx2*x2 + kfc*fc + u0`` [N]."""

    kx1: float
    kx2: float
    kfc: float
    u0: float

    def __call__(self, y: Measurement) -> float:
        return self.kx1 * y.x1 + self.kx2 * y.x2 + self.kfc * y.fc + self.u0


@dataclass(frozen=True, slots=True)
class AffineGuard:
    """Jump to mode ``target`` when ``w1*x1 + w2*x2 + w3*fc + w0 >= 0`` (``> 0`` if strict);
    weights in 1/mm, s/mm, 1/N (any common scale: only the sign matters)."""

    w1: float
    w2: float
    w3: float
    w0: float
    target: int
    strict: bool = False

    @property
    def coefficients(self) -> tuple[float, float, float, float]:
        """``(w1, w2, w3, w0)``: the form ``cells._linear`` locates."""
        return (self.w1, self.w2, self.w3, self.w0)

    @property
    def threshold(self) -> float:
        """The constant's magnitude: the scale of the simulator's boundary tolerance (for
        ``fc - gamma >= 0`` it is gamma, as for the built-in ``Guard``)."""
        return abs(self.w0)

    @property
    def signal(self) -> str:
        """What the guard reads: "fc" or "x1" when only that one, else "affine" (jumps.csv)."""
        if self.w1 == 0.0 and self.w2 == 0.0:
            return "fc"
        if self.w2 == 0.0 and self.w3 == 0.0:
            return "x1"
        return "affine"

    @property
    def sense(self) -> int:
        """As ``control.Guard.sense`` for a single-signal guard: +1 (``>=`` a level), -1
        (``<=``); 0 for a guard that reads more than one signal."""
        sig = self.signal
        w = self.w3 if sig == "fc" else self.w1 if sig == "x1" else 0.0
        return 1 if w > 0.0 else -1 if w < 0.0 else 0

    @property
    def level(self) -> float | None:
        """The level of a single-signal guard, ``-w0/w`` [N or mm] (gamma for ``fc - gamma
        >= 0``); None for a multi-signal or constant guard."""
        sig = self.signal
        w = self.w3 if sig == "fc" else self.w1 if sig == "x1" else 0.0
        return -self.w0 / w if w != 0.0 else None

    def measured(self, x1: float, x2: float, fc: float) -> float:
        """``Jump.value``: fc [N] or x1 [mm] for a single-signal guard, else the guard's
        left side without the constant, ``w1*x1 + w2*x2 + w3*fc``."""
        sig = self.signal
        if sig == "fc":
            return fc
        if sig == "x1":
            return x1
        return self.w1 * x1 + self.w2 * x2 + self.w3 * fc

    def value(self, y: Measurement) -> float:
        """``w1*x1 + w2*x2 + w3*fc + w0`` at ``y``, the zero coefficients' terms left out
        (so that ``fc - gamma`` is computed as ``1.0*fc + (-gamma)``, the same number as
        the threshold form, and an infinite x1 does not make an fc guard NaN)."""
        v = 0.0
        first = True
        for w, x in ((self.w1, y.x1), (self.w2, y.x2), (self.w3, y.fc)):
            if w != 0.0:
                v = w * x if first else v + w * x
                first = False
        return self.w0 if first else v + self.w0

    def active(self, y: Measurement) -> bool:
        v = self.value(y)
        return v > 0.0 if self.strict else v >= 0.0


@dataclass(frozen=True)
class AffineController:
    """An N-mode affine hybrid controller (the ``Controller`` protocol: ``law``, ``guards``,
    ``output``, ``jump``, ``settle``); ``modes`` are the mode names (``q`` is an index)."""

    modes: tuple[str, ...]
    laws: tuple[Affine, ...]
    guard_table: tuple[tuple[AffineGuard, ...], ...]  #: per mode, in file order
    name: str = "affine"

    def law(self, q: int) -> Affine:
        return self.laws[q]

    def guards(self, q: int) -> tuple[AffineGuard, ...]:
        return self.guard_table[q]

    def output(self, q: int, y: Measurement) -> float:
        """Input ``u`` [N] in mode ``q`` for measurement ``y``."""
        return self.laws[q](y)

    def jump(self, q: int, y: Measurement) -> int:
        """The target of the first active guard of ``q``, else ``q``."""
        for g in self.guard_table[q]:
            if g.active(y):
                return g.target
        return q

    def settle(self, q: int, y: Measurement, max_jumps: int = 16) -> int:
        """Apply jumps until ``y`` is in the flow set of the mode (one sampling instant)."""
        for _ in range(max_jumps):
            nq = self.jump(q, y)
            if nq == q:
                break
            q = nq
        return q

    def index(self, mode: int | str) -> int:
        """A mode's index from its index or its name."""
        return mode if isinstance(mode, int) else self.modes.index(mode)

    def loop_rate(self, ke: float, be: float, mass: float) -> float:
        """Fastest rate [1/s] of any mode's closed loop in contact (``fc = ke*x1 + be*x2``):
        max over modes of ``|a1|`` and ``sqrt(|a0|)`` of ``x1'' + a1 x1' + a0 x1 = b0``,
        ``a0 = -(a + (c - 1)*ke)/m``, ``a1 = -(b + (c - 1)*be)/m`` (for the built-in laws the
        same numbers as ``scenario.loop_rate``); free flight (``fc = 0``) included."""
        rate = 0.0
        for law in self.laws:
            k = law.kfc - 1.0
            for f1, f2 in ((ke, be), (0.0, 0.0)):
                a0 = -(law.kx1 + k * f1) / mass
                a1 = -(law.kx2 + k * f2) / mass
                rate = max(rate, abs(a1), math.sqrt(abs(a0)))
        return rate

    def to_tables(self) -> dict[str, Any]:
        """The ``[controller]`` ``mode`` and ``guard`` arrays of this controller (the schema)."""
        modes = [{"name": n, "u": _nonzero({"x1": a.kx1, "x2": a.kx2, "fc": a.kfc,
                                            "const": a.u0})}
                 for n, a in zip(self.modes, self.laws, strict=True)]
        guards = [{"from": self.modes[q], "to": self.modes[g.target],
                   "when": _nonzero({"x1": g.w1, "x2": g.w2, "fc": g.w3, "const": g.w0}),
                   "strict": g.strict}
                  for q, gs in enumerate(self.guard_table) for g in gs]
        return {"mode": modes, "guard": guards}


def _nonzero(d: dict[str, float]) -> dict[str, float]:
    return {k: v for k, v in d.items() if v != 0.0}


def _coefficients(where: str, value: Any) -> dict[str, float]:
    if not isinstance(value, dict):
        raise ScenarioError(where, "must be an inline table of coefficients "
                                   f"({', '.join(_U_KEYS)}), got {type(value).__name__}")
    out: dict[str, float] = {}
    for k, v in value.items():
        if k not in _U_KEYS:
            raise ScenarioError(f"{where}.{k}", "unknown coefficient" + suggest(k, _U_KEYS, "valid"))
        if isinstance(v, bool) or not isinstance(v, (int, float)):
            raise ScenarioError(f"{where}.{k}", f"must be a number, got {type(v).__name__} {v!r}")
        if not math.isfinite(v):
            raise ScenarioError(f"{where}.{k}", f"must be finite, got {v!r}")
        out[k] = float(v)
    return out


def _table(where: str, value: Any, keys: tuple[str, ...], required: tuple[str, ...]
           ) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise ScenarioError(where, f"must be a table, got {type(value).__name__}")
    for k in value:
        if k not in keys:
            raise ScenarioError(f"{where}.{k}", f"unknown key; valid keys: {', '.join(keys)}")
    for k in required:
        if k not in value:
            raise ScenarioError(f"{where}.{k}", "required")
    return value


def parse(modes: Any, guards: Any, prefix: str = "controller") -> AffineController:
    """The controller of the ``mode`` and ``guard`` arrays of a ``[controller]`` table; a bad
    value raises ``ScenarioError`` naming it (e.g. ``controller.guard[1].to``)."""
    if modes is None:
        raise ScenarioError(f"{prefix}.mode", "required with law = 'affine' "
                                              "(one [[controller.mode]] table per mode)")
    if not isinstance(modes, list) or not modes:
        raise ScenarioError(f"{prefix}.mode", "must be a non-empty array of tables "
                                              "([[controller.mode]])")
    if len(modes) > MAX_MODES:
        raise ScenarioError(f"{prefix}.mode", f"at most {MAX_MODES} modes, got {len(modes)}")
    names: list[str] = []
    laws: list[Affine] = []
    for i, m in enumerate(modes):
        where = f"{prefix}.mode[{i}]"
        m = _table(where, m, _MODE_KEYS, _MODE_KEYS)
        name = m["name"]
        if not isinstance(name, str) or not name:
            raise ScenarioError(f"{where}.name", f"must be a non-empty string, got {name!r}")
        if name in names:
            raise ScenarioError(f"{where}.name", f"duplicate mode name {name!r}")
        names.append(name)
        u = _coefficients(f"{where}.u", m["u"])
        laws.append(Affine(u.get("x1", 0.0), u.get("x2", 0.0), u.get("fc", 0.0),
                           u.get("const", 0.0)))
    if guards is None:
        guards = []
    if not isinstance(guards, list):
        raise ScenarioError(f"{prefix}.guard", "must be an array of tables ([[controller.guard]])")
    table: list[list[AffineGuard]] = [[] for _ in names]
    for i, g in enumerate(guards):
        where = f"{prefix}.guard[{i}]"
        g = _table(where, g, _GUARD_KEYS, ("from", "to", "when"))
        ends = []
        for key in ("from", "to"):
            v = g[key]
            if isinstance(v, bool) or not isinstance(v, (str, int)):
                raise ScenarioError(f"{where}.{key}", f"must be a mode name or index, got {v!r}")
            if isinstance(v, int):
                if not 0 <= v < len(names):
                    raise ScenarioError(f"{where}.{key}", f"mode index {v} out of range "
                                                          f"0..{len(names) - 1}")
                ends.append(v)
            elif v not in names:
                raise ScenarioError(f"{where}.{key}", f"unknown mode {v!r}; modes: "
                                                      f"{', '.join(names)}")
            else:
                ends.append(names.index(v))
        strict = g.get("strict", False)
        if not isinstance(strict, bool):
            raise ScenarioError(f"{where}.strict", f"must be true or false, got {strict!r}")
        w = _coefficients(f"{where}.when", g["when"])
        w1, w2, w3, w0 = (w.get(k, 0.0) for k in _U_KEYS)
        if w1 == w2 == w3 == 0.0 and (w0 < 0.0 or (w0 == 0.0 and strict)):
            raise ScenarioError(f"{where}.when", f"is constant and never true ({w0:g} "
                                                 f"{'>' if strict else '>='} 0): the guard "
                                                 "can never fire; give it an x1, x2 or fc "
                                                 "coefficient or remove it")
        if ends[0] == ends[1]:
            # a jump to its own mode changes nothing: wherever it holds it fires again at
            # once, for ever (always, when its condition is constant and true)
            always = w1 == w2 == w3 == 0.0 and (w0 > 0.0 or (w0 == 0.0 and not strict))
            raise ScenarioError(f"{where}.to", f"jumps to its own mode {names[ends[0]]!r}: an "
                                               "immediate Zeno loop" + (" (its condition is "
                                               "always true)" if always else " where it holds"))
        table[ends[0]].append(AffineGuard(w1, w2, w3, w0, ends[1], strict))
    return AffineController(tuple(names), tuple(laws), tuple(tuple(t) for t in table))


def from_switched(ctrl: Any) -> AffineController:
    """A built-in two-mode law (``control.HybridHysteresis``, ``Discontinuous``,
    ``Threshold``) as its ``AffineController`` (the ``machine`` it runs as: modes
    "position", "force", the same laws and guard coefficients)."""
    machine = ctrl.machine
    assert isinstance(machine, AffineController)
    return machine
