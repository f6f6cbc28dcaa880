"""Robust design over a box of surfaces ``ke in [ke_lo, ke_hi]``, ``be in [be_lo, be_hi]``.

One choice of ``kf, x1d, gamma1, gamma2`` that meets the paper's conditions (Lemma 5.1,
Sec. V a-e) at **every** plant of the box, or a ``DesignError`` naming the condition that
cannot hold across it, with the widest sub-interval that works. Units N, mm, s.

Each plant is certified by its **own** Lyapunov function ``V_F = z^T P_f z`` of Lemma 5.1,
``P_f = R(ke, be) diag(p1, p2) R^T`` (the paper's proof needs a V_F per plant; the controller
never uses P_f). ``certificate`` says which eigenvalue ratio a plant's P_f has:

* ``"fixed"``: ``p2/p1`` as given, at every plant (the paper's 400 for all of Table I);
* ``"per-plant"`` (default): the ratio at which the chosen kf is that plant's own Lemma 5.1
  midpoint ``B/A``, ``eps = p2/p1 = (1 + tau)/(kf ke + tau)``, ``tau = be^2/(ke^2 + be^2)``
  (per unit mass); kf is the paper's midpoint at the box's geometric centre with the given
  p1/p2. With a fixed ratio the Q_f > 0 interval of a plant is ``(1 ± sqrt(s))^2/(eps ke)``,
  about ±2 be/ke wide, so a fixed-ratio box can only span ke_hi/ke_lo of about 1 + 4 be/ke.

Modules: ``bounds`` (the branch and bound over (ke, be) boxes), ``conditions`` (the per-plant
closed forms and their monotone enclosures), ``search`` (``robust_design``, ``check_range``),
``result`` (``RobustDesign``, ``describe``).
"""

from .conditions import CERTIFICATES
from .result import Condition, RobustDesign, describe
from .search import check_range, robust_design

__all__ = ["CERTIFICATES", "Condition", "RobustDesign", "check_range", "describe",
           "robust_design"]
