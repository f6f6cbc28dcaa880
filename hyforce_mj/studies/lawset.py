"""The laws a study can name, and what a study needs to know about a law.

A study's law is one of:

* a built-in law ("hybrid", "discontinuous", "threshold"): ``controller.law`` set, the
  document's gains kept (the study scenario must be one of a built-in law);
* a shipped affine law ("impedance", "guarded", "spott": ``scenarios/law_*.toml``);
* ``"affine"`` (:data:`OWN`): the study scenario's own ``law = "affine"`` controller, as it is
  (the default law of every study on an affine scenario);
* a path to a TOML file (``*.toml``, a "law file"): its ``[controller]`` and ``initial.q``.

``with_law(raw, law)`` is a scenario document with ``law``'s controller: a shipped law or a
law file replaces ``[controller]`` and ``initial.q`` (its start mode) by the file's; the
file's other sections are not used (:func:`unused` says which of them differ from the study
scenario: the study's notes). Used by ``hyforce laws``, ``montecarlo``, ``basin``, ``sweep``.

What every study judges a run by, for any law (:func:`detection`, :func:`settling`):

* false detection: a jump out of the start mode taken while the true ``x1 < 0``
  (``trajectory.false_detections``; the built-in laws: q 0 -> 1);
* settled: the state is *certified* (``hyforce_mj.core.certificate``, Lemma 5.1) in the law's
  force-loop mode: q = 1 of a built-in law; the mode of an affine law whose input is
  ``u = fc + kf*(f - fc)`` (``x1``, ``x2`` coefficients 0, ``kf = 1 - c > 0``,
  ``f = d/kf > 0`` [N]) and whose guards out of it can only fire at ``fc <= g`` [N],
  ``x1 <= 0`` or never (``g`` the largest such level). A law without such a mode cannot be
  certified; it counts as settled when the true force ends in the band
  ``|fc - fd| <= BAND*fd`` (the laws study's "time into the band").
"""

from __future__ import annotations

import copy
import hashlib
import json
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

from ..core import certificate
from ..core.control import LAWS
from ..errors import InputError
from ..scenario import SECTIONS, SHIPPED, from_dict
from ..scenario.arm import ArmConfig

if TYPE_CHECKING:
    from ..scenario import Scenario

SHIPPED_LAWS = {"impedance": "law_impedance", "guarded": "law_guarded", "spott": "law_spott"}
LAW_NAMES = (*LAWS, *SHIPPED_LAWS)
OWN = "affine"  #: the study scenario's own affine law
BAND = 0.05  #: the force band, a fraction of fd (the laws study's; settled without certificate)


def is_file(law: str) -> bool:
    """Whether ``law`` names a law file (a path ending in ``.toml``)."""
    return law.endswith(".toml")


def label(law: str) -> str:
    """The law's name in tables: a law file's stem, else the name itself."""
    return Path(law).stem if is_file(law) else law


def check_laws(laws: Any, field: str) -> tuple[str, ...]:
    """``laws`` as a tuple of distinct study laws (module docstring); else ``InputError``
    naming ``field``."""
    out = tuple(laws) if isinstance(laws, list | tuple) else (laws,)
    if not out or not all(isinstance(v, str) for v in out):
        raise InputError(field, f"must be a non-empty list of law names, got {laws!r}")
    for v in out:
        if v not in LAW_NAMES and v != OWN and not is_file(v):
            raise InputError(field, f"unknown law {v!r}: one of {', '.join(LAW_NAMES)}, "
                                    f"{OWN!r} (the scenario's own affine law) or a .toml file")
    labels = [label(v) for v in out]
    if len(set(labels)) != len(labels):
        raise InputError(field, f"must be distinct laws (a law file is named by its stem), "
                                f"got {out!r}")
    return out


def own_default(sc: Scenario, laws: tuple[str, ...], default: tuple[str, ...]
                ) -> tuple[str, ...]:
    """A study's laws on ``sc``: ``(OWN,)`` when ``sc`` is an affine law and ``laws`` is the
    study's default list of built-in laws (which need a built-in scenario), else ``laws``."""
    return (OWN,) if sc.affine is not None and tuple(laws) == tuple(default) else laws


def law_file(path: str | Path, field: str = "laws.laws") -> dict[str, Any]:
    """The validated document of a law file; a bad file is refused in one line naming the
    bad field and the file (``InputError``)."""
    from ..scenario import load, resolve

    if not resolve(path).is_file():
        raise InputError(field, f"no such law file: {path}")
    try:
        sc = load(path)
    except InputError as e:
        raise InputError(e.field or field, f"{e.message} (in the law file {path})") from None
    if "controller" not in sc.raw:
        raise InputError(field, f"law file {path} has no [controller] table")
    return sc.raw


def with_law(raw: dict[str, Any], law: str, other: dict[str, Any] | None = None,
             field: str = "laws.laws") -> dict[str, Any]:
    """``raw`` (a scenario document, not changed) with ``law``'s controller; ``other``: the
    document to take an affine law's controller from (default: the shipped file of ``law``,
    or the law file ``law``); ``field`` names the study's laws in an error."""
    r = copy.deepcopy(raw)
    ctrl = dict(r.get("controller", {}))
    if other is None and law == OWN:
        if ctrl.get("law") != "affine":
            raise InputError(field, f"{OWN!r} is the scenario's own affine law; this "
                                    f"scenario's law is {ctrl.get('law', 'hybrid')!r}")
        return r
    if other is None and law in LAWS:
        if ctrl.get("law") == "affine":
            raise InputError(field, f"{law!r} needs a scenario of a built-in law (its "
                                    f"gains), not an affine law (its own law: {OWN!r})")
        ctrl["law"] = law
        r["controller"] = ctrl
        return r
    if other is None:
        if is_file(law):
            other = law_file(law, field)
        elif law not in SHIPPED_LAWS:
            raise InputError(field, f"unknown law {law!r}: one of {', '.join(LAW_NAMES)}")
        else:
            other = tomllib.loads((SHIPPED / f"{SHIPPED_LAWS[law]}.toml").read_text())
    r["controller"] = copy.deepcopy(other.get("controller", {}))
    init = dict(r.get("initial", {}))
    init["q"] = other.get("initial", {}).get("q", 0)
    r["initial"] = init
    return r


def law_scenario(sc: Scenario, law: str, field: str = "laws.laws") -> Scenario:
    """``sc`` with ``law``'s controller (as :func:`with_law` gives the document): a built-in
    law on a scenario of a built-in law is a typed variant (``Scenario.replace``: the same
    law is ``sc`` itself, another one re-resolves the gains for it); an affine law's tables go
    through the document (``from_dict``, once per law and study)."""
    if sc.affine is None and law in LAWS:
        return sc if sc.controller.law == law else sc.replace(controller={"law": law})
    if sc.affine is not None and law == OWN:
        return sc
    return from_dict(with_law(sc.raw, law, field=field), name=sc.name,
                     source_hash=sc.source_hash)


def unused(sc: Scenario, other: dict[str, Any], name: str) -> str | None:
    """A note on the keys of the law file ``other`` (named ``name``) that the study does not
    use (all but ``[controller]`` and ``initial.q``) and that differ from the study scenario
    ``sc`` (its given value, else its default); None when there is none."""
    diff = []
    for sec, table in other.items():
        if sec == "controller" or not isinstance(table, dict):
            continue
        mine = sc.raw.get(sec, {}) if isinstance(sc.raw.get(sec), dict) else {}
        for key, v in table.items():
            if sec == "initial" and key == "q":
                continue
            if key in mine:
                ours: Any = mine[key]
            elif sec in SECTIONS:
                ours = getattr(getattr(sc, sec), key, None)
            else:
                ours = None
            if not _same(v, ours):
                diff.append(f"{sec}.{key} = {v!r} (scenario: "
                            f"{'not set' if ours is None else repr(ours)})")
    if not diff:
        return None
    return (f"law file {name}: only its [controller] and initial.q are used; not used (the "
            "study scenario's values apply): " + ", ".join(diff))


def _same(a: Any, b: Any) -> bool:
    if isinstance(a, int | float) and isinstance(b, int | float) and not isinstance(a, bool):
        return float(a) == float(b)
    return bool(a == b)


def notes(sc: Scenario, laws: tuple[str, ...], field: str) -> list[str]:
    """The study's notes on its law files (:func:`unused`), in law order."""
    out = []
    for law in laws:
        if is_file(law):
            n = unused(sc, law_file(law, field), law)
            if n:
                out.append(n)
    return out


def files_hash(laws: tuple[str, ...], field: str) -> dict[str, str]:
    """Per law file, the SHA-256 of its controller and start mode (a journal's
    fingerprint: a changed file is another study); empty without law files."""
    out = {}
    for law in laws:
        if is_file(law):
            doc = law_file(law, field)
            used = {"controller": doc["controller"], "q": doc.get("initial", {}).get("q", 0)}
            out[law] = hashlib.sha256(json.dumps(used, sort_keys=True).encode()).hexdigest()
    return out


def detection(sc: Scenario) -> tuple[int, int | None]:
    """``(leaves, enters)`` of ``trajectory.false_detections`` for ``sc``'s law: (0, 1) for a
    built-in law, (start mode, any other) for an affine one."""
    return (0, 1) if sc.affine is None else (sc.initial.q, None)


def start_mode(sc: Scenario) -> int:
    """The mode a study starts its runs in: 0 for a built-in law, the affine law's own
    ``initial.q`` (its approach mode) otherwise."""
    return 0 if sc.affine is None else sc.initial.q


@dataclass(frozen=True)
class Settling:
    """How a study judges a run of a law settled (module docstring): ``cert`` (None: no
    certificate; then the force band) in mode ``mode``; ``fd`` [N]."""

    cert: certificate.Certificate | None
    mode: int | None
    fd: float

    def certified(self, x1: float, x2: float, q: int) -> bool:
        """The state is in the certified set of the force mode."""
        return self.cert is not None and q == self.mode and self.cert.value(x1, x2) < \
            self.cert.level

    def settled(self, x1: float, x2: float, q: int, fc: float) -> bool:
        """Certified, or (no certificate) the true force ``fc`` [N] in the band."""
        if self.cert is not None:
            return self.certified(x1, x2, q)
        return bool(abs(fc - self.fd) <= BAND * self.fd)

    def stop(self, t: float, q: int, x1: float, x2: float) -> bool:
        """``certified`` as ``run(stop=...)`` calls it (time [s] unused)."""
        return self.certified(x1, x2, q)

    def stop_condition(self) -> certificate.QuadraticStop | None:
        """:meth:`stop` as data (a ``core.certificate.QuadraticStop``: the same test, which
        the arm's compiled closed loop runs too); None without a certificate."""
        if self.cert is None or self.mode is None:
            return None
        return self.cert.stop_in(self.mode)

    @property
    def rule(self) -> str:
        """The settling rule in words (the studies' markdown)."""
        if self.cert is not None:
            return f"certified in mode {self.mode} (Lemma 5.1)"
        return f"no certificate: final |fc - fd| <= {BAND * 100:g} % fd"

    def to_dict(self) -> dict[str, Any] | None:
        """The certificate's numbers and its mode (None without certificate)."""
        if self.cert is None:
            return None
        return self.cert.to_dict() | {"mode": self.mode}


def force_loop(sc: Scenario) -> tuple[int, float, float, float | None] | None:
    """An affine law's certifiable force-loop mode (module docstring) as (mode, kf, f [N],
    leave g [N] or None), the first in mode order; None when it has none."""
    ctrl = sc.affine
    if ctrl is None:
        return None
    for q, a in enumerate(ctrl.laws):
        kf = 1.0 - a.kfc
        if a.kx1 != 0.0 or a.kx2 != 0.0 or not kf > 0.0 or not a.u0 / kf > 0.0:
            continue
        leave: float | None = None
        ok = True
        for g in ctrl.guards(q):
            if g.w1 == g.w2 == g.w3 == 0.0:  # constant: always or never
                ok = not (g.w0 > 0.0 or (g.w0 == 0.0 and not g.strict))
            elif g.signal == "fc" and g.sense < 0 and g.level is not None:
                leave = g.level if leave is None else max(leave, g.level)
            elif g.signal == "x1" and g.sense < 0 and g.level is not None and g.level <= 0:
                pass  # fires at x1 <= level <= 0 only: the certified set lies in x1 > 0
            else:
                ok = False
            if not ok:
                break
        if ok:
            return q, kf, a.u0 / kf, leave
    return None


def settling(sc: Scenario) -> Settling:
    """How runs of ``sc``'s law (on its true surface) are judged settled (module docstring).
    Measurement noise certifies nothing (``certificate_of``)."""
    fd = float(sc.controller.fd)  # type: ignore[arg-type]
    if sc.affine is None:
        return Settling(certificate_of(sc), 1, fd)
    loop = force_loop(sc)
    n = sc.noise
    noisy = n.force_std > 0 or n.position_std > 0 or n.velocity_std > 0
    if loop is None or noisy or sc.environment.model != "kelvin_voigt":
        return Settling(None, None if loop is None else loop[0], fd)
    q, kf, f, leave = loop
    e, c = sc.environment, sc.controller
    cert = certificate.make(e.ke, e.be, f, kf, sc.plant.mass, c.p1, c.p2, leave)
    return Settling(cert, q, fd)


def force_mode(sc: Scenario) -> int | None:
    """The law's force mode: 1 for a built-in law; an affine law's mode named "force", else
    its force-loop mode (:func:`force_loop`); None when it has neither."""
    if sc.affine is None:
        return 1
    if "force" in sc.affine.modes:
        return sc.affine.modes.index("force")
    loop = force_loop(sc)
    return None if loop is None else loop[0]


def certificate_of(sc: Scenario) -> certificate.Certificate | None:
    """The certificate of a scenario's law and gains on its true surface, or None (noisy
    measurement, no force gain in Lemma 5.1's interval, a threshold at or above fd, a surface
    that is not Kelvin-Voigt: Lemma 5.1 is for fc = ke*x1 + be*x2)."""
    n = sc.noise
    if n.force_std > 0 or n.position_std > 0 or n.velocity_std > 0 \
            or sc.environment.model != "kelvin_voigt":
        return None
    c = sc.controller
    leave = {"hybrid": c.gamma1, "threshold": c.gamma}.get(c.law)
    if c.kf is None or c.fd is None:
        return None
    return certificate.make(sc.environment.ke, sc.environment.be, float(c.fd), float(c.kf), sc.plant.mass,
                c.p1, c.p2, None if leave is None else float(leave))


def control_period(sc: Scenario) -> float:
    """The arm's control period [s] for ``sc`` (its ``[arm]``, or the default one a reduced
    scenario gets on the arm)."""
    return float((sc.arm if sc.arm is not None else ArmConfig()).control_period)


def with_sensor(made: tuple[Any, str, dict[str, Any]], sensor: dict[str, Any]
                ) -> tuple[Any, str, dict[str, Any]]:
    """A study's (table, markdown, meta) with what shaped its measurement
    (``sim.sensing.describe_runs``): ``meta["sensor"]`` always, a ``sensor: ...`` line in the
    markdown where anything but the true state reached the controller (noise, a stage)."""
    table, md, meta = made
    if not sensor["ideal"]:
        md += "\n" + sensor["text"] + ".\n"
    return table, md, {**meta, "sensor": sensor}
