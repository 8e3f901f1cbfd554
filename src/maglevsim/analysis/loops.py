"""Loops broken for margins: at one corner's control input, or in one modal channel.

Sign convention: a loop transfer ``L(s)`` here is the one that closes as ``1 / (1 + L)``, the
critical point is ``-1``. The controller closes ``u = +G_PD s`` (docs/model.md), so cutting the wire
into ``u_k`` and injecting ``e`` there, the signal that returns from the controller is
``v_k = -L e``::

      e ──> u_k ──> plant (other corners closed) ──> s_k ──> G_PD ──> v_k = -L(s) e
                                                                      (closed: u_k = v_k)

Corner loops ``corner1..corner4``: one corner broken, the other three closed.

Modal loops ``heave``, ``roll``, ``pitch`` (and ``twist``): the four inputs are broken and seen
through the corner patterns ``V = [W, t]`` (the columns of ``W``, eq. 4, and the twist pattern
``t = [1, -1, -1, 1]`` orthogonal to them): ``u = V mu``, ``nu = V^-1 v``. The modal loop ``j``
injects ``mu_j`` and reads ``nu_j`` with the other three modal channels closed
(``mu_i = nu_i``); ``V^-1 = [(W^T W)^-1 W^T; t^T / 4]``, so on the ``u`` side this is the
pseudo-inverse of ``W``. Because the four corners are alike and ``W^T t = 0``, the channels do
not couple and the modal loop equals the diagonal entry ``(V^-1 L_4 V)_jj`` of the 4 x 4 loop.
The twist loop is identically zero: twist forces do not move the body (``W^T t = 0``), so the
gaps, and the sensors, never see them; the twist pattern has no feedback at all.
"""

from __future__ import annotations

import numpy as np

from ..blocks import kinematics, pd_controller
from ..errors import InputError
from ..geometry import CORNER_PATTERNS
from ..loop import balance, plant
from ..parameters import Parameters
from ..system import LinearSystem, connect, series_names

__all__ = ["LOOPS", "MODAL_LOOPS", "modal_basis", "loop_transfer"]

#: Loops for which margins are reported.
LOOPS: tuple[str, ...] = ("corner1", "corner2", "corner3", "corner4", "heave", "roll", "pitch")
#: Modal channels, in the order of the columns of :func:`modal_basis`.
MODAL_LOOPS: tuple[str, ...] = ("heave", "roll", "pitch", "twist")



def modal_basis(p: Parameters) -> np.ndarray:
    """``V = [W, t]``: corner vectors of heave [m/m], roll [m/rad], pitch [m/rad] and twist [-].

    Parameters
    ----------
    p : Parameters
        The vehicle (its ``w_v``, ``l_v`` set ``W``, eq. 4).

    Returns
    -------
    V : ndarray, shape (4, 4); column j is modal channel ``MODAL_LOOPS[j]``
    """
    return np.column_stack([kinematics(p), np.array(CORNER_PATTERNS["twist"], dtype=float)])


def _renamed(block: LinearSystem, outputs: tuple[str, ...]) -> LinearSystem:
    return LinearSystem(block.A, block.B, block.C, block.D, block.inputs, outputs, block.states,
                        {o: "V" for o in outputs}, block.input_units, block.state_scale)


def _static(D: np.ndarray, inputs: tuple[str, ...], outputs: tuple[str, ...]) -> LinearSystem:
    return LinearSystem(np.zeros((0, 0)), np.zeros((0, len(inputs))), np.zeros((len(outputs), 0)), D,
                        inputs, outputs, ())


def loop_transfer(p: Parameters, loop: str) -> LinearSystem:
    """The loop transfer ``L(s)`` broken at ``loop`` (closing as ``1 / (1 + L)``).

    Parameters
    ----------
    p : Parameters
        The vehicle.
    loop : str
        ``"corner1"`` .. ``"corner4"``, ``"heave"``, ``"roll"``, ``"pitch"`` or ``"twist"``.

    Returns
    -------
    LinearSystem
        Single input ``e_<loop>`` [V] (the signal injected at the break: the control voltage
        ``u_k``, or the modal coordinate ``mu_j`` of ``u = V mu``), single output ``L_<loop>``
        (``-v``: minus the signal returned by the controllers). Diagonally balanced.
    """
    pds = [_renamed(pd_controller(p, k), (f"v{k}",)) for k in range(1, 5)]
    irr = series_names("h")
    if loop in ("corner1", "corner2", "corner3", "corner4"):
        k = int(loop[-1])
        blocks = [plant(p)] + [pd_controller(p, j) for j in range(1, 5) if j != k] + [pds[k - 1]]
        raw = connect(blocks, irr + (f"u{k}",), (f"v{k}",), name=f"loop {loop}")
        ins = (f"u{k}",)
    elif loop in MODAL_LOOPS:
        V = modal_basis(p)
        mu = tuple(f"mu_{j}" for j in MODAL_LOOPS)
        nu = tuple(f"nu_{j}" for j in MODAL_LOOPS)
        to_u = _static(V, mu, series_names("u"))
        to_nu = _static(np.linalg.inv(V), series_names("v"), nu)
        wiring = {f"mu_{j}": f"nu_{j}" for j in MODAL_LOOPS if j != loop}
        raw = connect([plant(p), to_u, to_nu] + pds, irr + (f"mu_{loop}",), (f"nu_{loop}",),
                      wiring=wiring, name=f"loop {loop}")
        ins = (f"mu_{loop}",)
    else:
        raise InputError(f"loop: expected one of {', '.join(LOOPS + ('twist',))}, got {loop!r}")
    sys = raw.select(ins, raw.outputs)
    sys, _ = balance(sys)
    return LinearSystem(sys.A, sys.B, -sys.C, -sys.D, (f"e_{loop}",), (f"L_{loop}",), sys.states,
                        {f"L_{loop}": ""}, {f"e_{loop}": ""}, sys.state_scale)
