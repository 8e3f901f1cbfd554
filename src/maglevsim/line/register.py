"""A pass registered to the line's chainage by its joints.

A pass's positions ``x`` come from its odometer: ``x = chainage_start + integral of the speed``,
off the true chainage by a start error (metres), a scale error (0.2 % is 20 m over 10 km) and
slip (a slowly varying error). The joints the estimator detects are landmarks: matched to the
line's joint registry, they give the map ``chainage = m(x)`` along the whole pass.

The map is piecewise linear in ``x`` with knots every ``knot_spacing`` (50 m: the slip of an odometer over
``knot_spacing`` must be close to linear, and 50 m holds several joints of each rail): a line
``a + b x`` for the start and scale, bent at the knots for the slip. It is found in three steps:

1. **Seeding** (RANSAC-like on the joint-spacing pattern). Every pair of a detected joint and a
   registry joint of the same rail within ``search`` of it proposes an offset ``a = c - x``; each
   proposal, with each scale on a grid (``1 +- max_scale`` by ``scale_step``), is scored by how many detections of the pass's first ``seed_length`` land within
   ``seed_gate`` of a registry joint. The irregular spacing of the girders (12 to 25 m) makes
   one offset win clearly; when a proposal at least ``2 seed_gate`` away scores nearly as well
   (``ambiguity``: a regular stretch of girders), the odometer's start decides if it is within a
   quarter of the rivals' distance of one of them, else the pass is refused as ambiguous.
2. **Tracking**: the matches of the seed fit ``a + b x``; the pass is then followed in steps of
   ``knot_spacing``, each step's detections matched within ``seed_gate`` of the line fitted to the
   matches of the last ``track_length`` before it. Where the pass stood or crawled (``breaks``:
   the stretches the estimator left out, slower than its ``min_speed``, where a tachometer
   integrates its own noise) the map may jump: the stretch after it is seeded again, offsets
   within ``jump`` of the prediction scored on its first ``seed_length``, as in step 1. A step
   whose detections mostly match nothing is such a jump the pass did not announce, and is seeded
   again the same way.
3. **Bending**: in each piece between jumps, a piecewise linear map with knots every
   ``knot_spacing`` is fitted by least squares to the matches (with a small penalty on the second
   difference of its knot values, so a stretch without joints follows its neighbours), the
   matches re-made within ``gate`` of it and outliers beyond ``5`` robust standard deviations
   (and ``outlier``) dropped, three times.

The registration's residual is the RMS and the worst of ``m(x_i) - c_i`` over the matched joints.
A pass is refused (:class:`~maglevsim.errors.LineError`, one line with the reason) when it has
too few joints matched (``min_matched``), too small a share of its detections matched
(``min_share``: a record from another line), or too large a residual (``max_rms``).

Where the line has no registry, :func:`build_registry` makes one from passes: the joints of the
first pass are the landmarks, every pass is registered to them (its joints that match none
becoming landmarks of their own), and each landmark's chainage is
the mean over the passes of where each pass's map puts it in the pass's own odometer
positions, ``m_i^-1(c)`` (the odometers' errors, start, scale and slip, average out across
passes; every pass that covers a landmark counts, seen or missed, so a missed joint biases nothing); landmarks seen in fewer than ``min_share`` of the
passes are dropped.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pandas as pd

from ..errors import LineError
from .spec import RAILS

__all__ = ["Registration", "build_registry", "detections_of", "register_joints", "register_pass", "stops_of"]


@dataclass(frozen=True, eq=False)
class Registration:
    """A pass's map to the line's chainage, and how well the joints fit it.

    Parameters
    ----------
    knots : ndarray, shape (k,), [m]
        Pass positions ``x`` of the map's knots.
    values : ndarray, shape (k,), [m]
        Chainage at each knot; linear between them and beyond the ends.
    matches : DataFrame
        One row per detected joint: ``index`` (into the detections), ``rail``, ``x`` [m],
        ``chainage`` [m] (registered, ``m(x)``), ``joint_id`` (the registry joint matched, -1
        when none: an extra joint), ``registry_chainage`` [m] (nan when none), ``residual`` [m].
    missed : int
        Registry joints within the pass's registered span that no detection matched.
    rms, worst : float, [m]
        Of the residuals of the matched joints.
    scale : float
        Mean ``dm/dx`` (1 + the odometer's scale error, with a sign: > 1 when the odometer reads short).
    offset : float, [m]
        ``m(x_0) - x_0`` at the first detection.
    breaks : ndarray, shape (p - 1,), [m]
        Pass positions where the map jumps (a stop, or a jump found by the tracking): the map's
        ``p`` pieces are ``x < breaks[0]``, ..., ``x >= breaks[-1]``; ``knots`` and ``values``
        are the pieces' knots one after the other (``pieces``).
    sizes : tuple of int
        How many of ``knots`` each piece has (empty: one piece).
    """

    knots: np.ndarray
    values: np.ndarray
    matches: pd.DataFrame
    missed: int
    rms: float
    worst: float
    scale: float
    offset: float
    breaks: np.ndarray = field(default_factory=lambda: np.zeros(0))
    sizes: tuple = ()

    @property
    def pieces(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """The map's pieces between jumps, each ``(knots, values)``."""
        sizes = self.sizes or (self.knots.size,)
        ends = np.cumsum((0,) + tuple(sizes))
        return [(self.knots[a:b], self.values[a:b]) for a, b in zip(ends[:-1], ends[1:])]

    def chainage(self, x) -> np.ndarray:
        """The registered chainage [m] of pass positions ``x``.

        Parameters
        ----------
        x : float or array_like, [m]
            Odometer positions of the pass.
        """
        x = np.asarray(x, dtype=float)
        piece = np.searchsorted(self.breaks, x, side="right")
        out = np.empty(x.shape)
        for p, (k, v) in enumerate(self.pieces):
            sel = piece == p
            out[sel] = _piece_map(k, v, x[sel])
        return float(out) if out.ndim == 0 else out

    def position(self, chainage) -> np.ndarray | float:
        """The pass position [m] of ``chainage``: the inverse of :meth:`chainage`.

        Parameters
        ----------
        chainage : float or array_like, [m]
        """
        c = np.asarray(chainage, dtype=float)
        pieces = self.pieces
        out = _piece_map(pieces[0][1], pieces[0][0], c)
        # each piece owns the chainage from where it starts (its map at its first break) on
        for p in range(1, len(pieces)):
            k, v = pieces[p]
            start = _piece_map(k, v, np.array([self.breaks[p - 1]]))[0]
            out = np.where(c >= start, _piece_map(v, k, c), out)
        return float(out) if out.ndim == 0 else out

    @property
    def matched(self) -> int:
        """Number of detections matched to a registry joint."""
        return int((self.matches["joint_id"] >= 0).sum())


def detections_of(estimate) -> pd.DataFrame:
    """The joints of an estimate as a table.

    Parameters
    ----------
    estimate : maglevsim.monitoring.Estimate

    Returns
    -------
    DataFrame
        ``rail``, ``x`` [m], ``height`` [m], ``height_std`` [m].
    """
    rows = [(j.rail, j.x, j.height, j.height_std) for j in estimate.joints]
    return pd.DataFrame(rows, columns=["rail", "x", "height", "height_std"]).astype(
        {"x": float, "height": float, "height_std": float})


def _piece_map(k: np.ndarray, v: np.ndarray, x: np.ndarray) -> np.ndarray:
    """One piece's map: linear between its knots and beyond its ends (``_piece_map(v, k, c)`` is its
    inverse)."""
    if k.size == 1:
        return v[0] + (x - k[0])
    out = np.interp(x, k, v)
    out = np.where(x < k[0], v[0] + (x - k[0]) * (v[1] - v[0]) / (k[1] - k[0]), out)
    return np.where(x > k[-1], v[-1] + (x - k[-1]) * (v[-1] - v[-2]) / (k[-1] - k[-2]), out)


def stops_of(estimate) -> list[tuple[float, float]]:
    """The stretches of pass positions an estimate left out, slower than its ``min_speed``.

    Parameters
    ----------
    estimate : maglevsim.monitoring.Estimate

    Returns
    -------
    list of (float, float), [m]
        ``info["speed_pieces"]["not_estimated_m"]`` (none for an estimate at one speed).
    """
    info = estimate.info if isinstance(estimate.info, dict) else {}
    return [(float(lo), float(hi)) for lo, hi in (info.get("speed_pieces") or {}).get("not_estimated_m", [])]


def _hat(x: np.ndarray, knots: np.ndarray) -> np.ndarray:
    """Design matrix of the piecewise linear map (hat functions on ``knots``, linear beyond)."""
    n, k = x.size, knots.size
    a = np.zeros((n, k))
    if k == 1:
        a[:, 0] = 1.0
        return a
    idx = np.clip(np.searchsorted(knots, x, side="right") - 1, 0, k - 2)
    w = (x - knots[idx]) / (knots[idx + 1] - knots[idx])
    a[np.arange(n), idx] = 1.0 - w
    a[np.arange(n), idx + 1] = w
    return a


def _nearest(c_hat: np.ndarray, rails: np.ndarray, registry: dict[str, tuple[np.ndarray, np.ndarray]], gate: float):
    """Nearest registry joint of the same rail to each prediction, within ``gate``; each registry
    joint matched once (the closest prediction keeps it). Returns (joint index or -1, registry chainage)."""
    out_id = np.full(c_hat.size, -1, dtype=np.int64)
    out_c = np.full(c_hat.size, np.nan)
    for rail, (chain, ids) in registry.items():
        sel = np.flatnonzero(rails == rail)
        if sel.size == 0 or chain.size == 0:
            continue
        pos = np.clip(np.searchsorted(chain, c_hat[sel]), 1, chain.size - 1) if chain.size > 1 else \
            np.zeros(sel.size, dtype=int)
        if chain.size > 1:
            left = chain[pos - 1]
            right = chain[pos]
            pick = np.where(np.abs(c_hat[sel] - left) <= np.abs(c_hat[sel] - right), pos - 1, pos)
        else:
            pick = pos
        d = np.abs(c_hat[sel] - chain[pick])
        ok = d <= gate
        # one detection per registry joint: the closest
        order = np.argsort(d)
        taken = set()
        for o in order:
            if not ok[o] or pick[o] in taken:
                continue
            taken.add(pick[o])
            out_id[sel[o]] = ids[pick[o]]
            out_c[sel[o]] = chain[pick[o]]
    return out_id, out_c


def _registry_by_rail(registry: pd.DataFrame) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    out = {}
    for rail in RAILS:
        r = registry[registry["rail"] == rail].sort_values("chainage")
        out[rail] = (r["chainage"].to_numpy(float), r["joint_id"].to_numpy(np.int64))
    return out


def _fit_line(x, c):
    if x.size < 2 or np.ptp(x) < 1e-6:
        return float(np.mean(c - x)), 1.0
    b, a = np.polyfit(x, c, 1)
    return float(a), float(b)


def register_joints(detections: pd.DataFrame, registry: pd.DataFrame, *, knot_spacing: float = 50.0,
                    search: float = 60.0, seed_length: float = 150.0, seed_gate: float = 0.3,
                    max_scale: float = 0.006, scale_step: float = 0.0015,
                    gate: float = 0.15, min_matched: int = 6, min_share: float = 0.5, max_rms: float = 0.02,
                    ambiguity: float = 0.8, outlier: float = 0.02, track_length: float = 300.0, jump: float = 5.0,
                    breaks=None, where: str = "pass") -> Registration:
    """Register detected joints to a joint registry (module docstring).

    Parameters
    ----------
    detections : DataFrame
        ``rail``, ``x`` [m] (the pass's odometer position of each detected joint).
    registry : DataFrame
        ``joint_id``, ``rail``, ``chainage`` [m] (:attr:`maglevsim.line.Line.joints`).
    knot_spacing : float, [m]
        Spacing of the map's knots along the pass.
    search : float, [m]
        Largest start error looked for.
    seed_length : float, [m]
        Stretch at the pass's start the seed is scored on.
    max_scale, scale_step : float
        Largest odometer scale error looked for by the seed, and the step of its grid.
    seed_gate, gate : float, [m]
        Match gate of the seed, and of the final map.
    min_matched : int
        Fewest matched joints of a registered pass.
    min_share : float
        Smallest share of the detections that must match.
    max_rms : float, [m]
        Largest RMS residual of a registered pass.
    outlier : float, [m]
        Matches are dropped as outliers beyond ``max(5 sigma, outlier)`` of the map (``sigma`` the
        residuals' robust standard deviation).
    ambiguity : float
        A second offset scoring this share of the best one's matches makes the seed ambiguous.
    track_length : float, [m]
        The tracking predicts each step from the matches of this much of the pass before it.
    jump : float, [m]
        Largest jump of the map looked for at a stop (or where the tracking loses the joints).
    breaks : sequence of (float, float), optional, [m]
        Stretches of the pass positions where the vehicle stood or crawled (the map may jump
        across each); :func:`register_pass` reads them from the estimate.
    where : str
        The pass, for messages.

    Returns
    -------
    Registration

    Raises
    ------
    LineError
        The pass cannot be registered, with the reason.
    """
    det = detections.reset_index(drop=True)
    x = det["x"].to_numpy(float)
    rails = det["rail"].to_numpy(str)
    n = x.size
    reg = _registry_by_rail(registry)
    n_reg = sum(v[0].size for v in reg.values())
    if n_reg == 0:
        raise LineError(f"{where}: cannot register: the line has no joint registry (build one with "
                        f"`maglevsim line ingest` on a line without girders, then `maglevsim line accept-joints`)")
    if n < min_matched:
        raise LineError(f"{where}: cannot register: too few joints detected ({n}, at least {min_matched} needed)")
    order = np.argsort(x)
    x0 = x[order[0]]
    # 1. seed: offsets proposed by pairs (detection, registry joint) near the pass's start
    first = x <= x0 + seed_length
    props = []
    for i in np.flatnonzero(first):
        chain = reg[rails[i]][0]
        lo, hi = np.searchsorted(chain, [x[i] - search, x[i] + search])
        props.extend(chain[lo:hi] - x[i])
    if not props:
        raise LineError(f"{where}: cannot register: no registry joint within {search:g} m of the pass's joints "
                        f"(a record from another line, or a start chainage far off)")
    props = np.unique(np.round(np.asarray(props), 3))
    xs = x[first]
    rs = rails[first]
    scales = 1.0 + np.arange(-max_scale, max_scale + 1e-12, scale_step)
    scores = np.empty((props.size, scales.size))
    for k, a in enumerate(props):
        for q, b in enumerate(scales):
            ids, _ = _nearest(x0 + a + b * (xs - x0), rs, reg, seed_gate)
            scores[k, q] = np.count_nonzero(ids >= 0)
    per_offset = scores.max(axis=1)
    best = int(np.argmax(per_offset))
    a_best = props[best]
    b_best = scales[int(np.argmax(scores[best]))]
    far = np.abs(props - a_best) > 2 * seed_gate + max_scale * seed_length
    if per_offset[best] < min(3, xs.size):
        raise LineError(f"{where}: cannot register: the joints' spacing matches no stretch of the line (at best "
                        f"{int(per_offset[best])} of {xs.size} joints; a record from another line?)")
    rivals = far & (per_offset >= ambiguity * per_offset[best])
    if rivals.any():
        # a regular stretch: the odometer's start decides, where it is closer to one offset than
        # a quarter of the offsets' spacing
        cands = np.flatnonzero(rivals | (np.abs(props - a_best) <= 2 * seed_gate))
        near = cands[np.argmin(np.abs(props[cands]))]
        gap = np.min(np.abs(props[rivals] - a_best))
        if abs(props[near]) < 0.25 * gap and per_offset[near] >= ambiguity * per_offset[best]:
            best = int(near)
            a_best = props[best]
            b_best = scales[int(np.argmax(scores[best]))]
            rivals = np.zeros_like(rivals)
    if rivals.any():
        raise LineError(f"{where}: cannot register: ambiguous start (offsets {a_best:+.2f} m and "
                        f"{props[rivals][np.argmax(per_offset[rivals])]:+.2f} m fit {int(per_offset[best])} and "
                        f"{int(per_offset[rivals].max())} joints)")
    # 2. track the pass from the seed, piece by piece (a new piece after each stop or jump)
    a, b = x0 + a_best - b_best * x0, b_best
    xmax = x[order[-1]]
    g0 = max(seed_gate, gate)
    stops = sorted(0.5 * (lo + hi) for lo, hi in (breaks if breaks is not None else ()) if x0 < 0.5 * (lo + hi) < xmax)
    pieces = [{"start": x0, "a": a, "b": b}]
    match = np.full(n, -1, dtype=np.int64)                 # the piece each matched detection belongs to
    chain_of = np.full(n, np.nan)

    def take(sel, a_, b_, piece):
        ids, c = _nearest(a_ + b_ * x[sel], rails[sel], reg, g0)
        idx = np.flatnonzero(sel)[ids >= 0]
        match[idx], chain_of[idx] = piece, c[ids >= 0]
        return idx.size

    def local_line(piece, upto):
        sel = (match == piece) & (x <= upto) & (x >= upto - track_length)
        if np.count_nonzero(sel) >= 3 and np.ptp(x[sel]) > 0.25 * track_length:
            return _fit_line(x[sel], chain_of[sel])
        sel = match == piece
        if np.count_nonzero(sel) >= 2:
            return _fit_line(x[sel], chain_of[sel])
        return pieces[piece]["a"], pieces[piece]["b"]

    def reseed(at, a_, b_):
        """The offset of the stretch from ``at`` against the line ``a_ + b_ x``: (offset, matches), or None."""
        sel = (x >= at) & (x <= at + seed_length)
        if np.count_nonzero(sel) < 3:
            return None
        pred = a_ + b_ * x[sel]
        props = []
        for xi_pred, rail in zip(pred, rails[sel]):
            chain = reg[rail][0]
            lo, hi = np.searchsorted(chain, [xi_pred - jump, xi_pred + jump])
            props.extend(chain[lo:hi] - xi_pred)
        if not props:
            return None
        props = np.unique(np.round(np.asarray(props), 3))
        score = np.array([np.count_nonzero(_nearest(pred + d, rails[sel], reg, seed_gate)[0] >= 0) for d in props])
        best = int(np.argmax(score))
        rivals = (np.abs(props - props[best]) > 2 * seed_gate) & (score >= ambiguity * score[best])
        if rivals.any():
            # a regular stretch: the prediction decides, as the odometer's start does for the seed
            gap_ = np.min(np.abs(props[rivals] - props[best]))
            near = int(np.argmin(np.where(score >= ambiguity * score[best], np.abs(props), np.inf)))
            if abs(props[near]) >= 0.25 * gap_:
                raise LineError(f"{where}: cannot register: ambiguous jump at {at:.1f} m of the pass (offsets "
                                f"{props[best]:+.2f} m and {props[rivals][np.argmax(score[rivals])]:+.2f} m fit "
                                f"{int(score[best])} and {int(score[rivals].max())} joints)")
            best = near
        if score[best] < 3:
            return None
        return float(props[best]), sel

    take(first, a, b, 0)
    pieces[0]["a"], pieces[0]["b"] = local_line(0, x0 + seed_length)
    pos = x0 + seed_length
    while pos < xmax:
        piece = len(pieces) - 1
        stop = next((q for q in stops if pos < q <= pos + knot_spacing), None)
        nxt = stop if stop is not None else min(pos + knot_spacing, xmax)
        a_l, b_l = local_line(piece, pos)
        sel = (x > pos) & (x <= nxt)
        ids, _ = _nearest(a_l + b_l * x[sel], rails[sel], reg, g0)
        lost = sel.sum() >= 3 and np.count_nonzero(ids >= 0) < 0.5 * sel.sum()
        at = stop if stop is not None else (pos if lost else None)
        if at is None:
            take(sel, a_l, b_l, piece)
            pos = nxt
            continue
        if stop is not None:
            take(sel, a_l, b_l, piece)
            a_l, b_l = local_line(piece, stop)
        found = reseed(at, a_l, b_l)
        if found is None or (stop is None and abs(found[0]) <= seed_gate):
            if stop is None:
                take(sel, a_l, b_l, piece)          # no jump after all: the step's matches as they are
            pos = nxt
            continue
        if stop is None:
            # the jump is inside the step: before the first detection the new offset explains and
            # the old one does not (those before it keep the old piece)
            # (looked for from the piece's last match: a short step before this one may hold it)
            mine = match == piece
            since = (x > (x[mine].max() if mine.any() else pos)) & (x <= nxt)
            old_ids, _ = _nearest(a_l + b_l * x[since], rails[since], reg, g0)
            new_ids, _ = _nearest(a_l + found[0] + b_l * x[since], rails[since], reg, g0)
            fresh = x[since][(new_ids >= 0) & (old_ids < 0)]
            if fresh.size:
                first_new = float(fresh.min())
                before = x[x < first_new]
                at = 0.5 * (float(before.max()) + first_new) if before.size else first_new
                take(since & (x < at), a_l, b_l, piece)
                found = reseed(at, a_l, b_l) or found
        d, stretch = found
        pieces.append({"start": at, "a": a_l + d, "b": b_l})
        take(stretch, a_l + d, b_l, piece + 1)
        pos = at + seed_length
    # pieces with too few matches for a map of their own join the piece before them
    kept = [0]
    for p in range(1, len(pieces)):
        if np.count_nonzero(match == p) >= 3:
            kept.append(p)
        else:
            match[match == p] = kept[-1]
    starts = np.array([pieces[p]["start"] for p in kept])
    breaks_out = starts[1:]
    piece_of = np.searchsorted(breaks_out, x, side="right")
    # 3. bend each piece at its knots
    lam = 1e-3
    keep = np.ones(n, dtype=bool)
    all_knots, all_values, sizes = [], [], []
    for q, p in enumerate(kept):
        mine = piece_of == q
        xs_p = x[mine]
        lo_p, hi_p = (xs_p.min(), xs_p.max()) if xs_p.size else (starts[q], starts[q])
        nk = max(2, int(np.ceil((hi_p - lo_p) / knot_spacing)) + 1)
        knots = np.linspace(lo_p, hi_p, nk) if hi_p > lo_p else np.array([lo_p])
        sel = match == p
        a_p, b_p = _fit_line(x[sel], chain_of[sel]) if np.count_nonzero(sel) >= 2 else (pieces[p]["a"], pieces[p]["b"])
        values = a_p + b_p * knots
        g = g0
        for it in range(4):
            if it == 0:                                    # the tracking's matches first
                ok, c = match[mine] == p, chain_of[mine]
            else:
                m_hat = _map(knots, values, xs_p)
                ids, c = _nearest(m_hat, rails[mine], reg, g)
                ok = (ids >= 0) & keep[mine]
            if ok.sum() < 2:
                break
            A = _hat(xs_p[ok], knots)
            D = np.diff(np.eye(knots.size), 2, axis=0) if knots.size > 2 else np.zeros((0, knots.size))
            lhs = A.T @ A + lam * D.T @ D + 1e-9 * np.eye(knots.size)
            values = np.linalg.solve(lhs, A.T @ c[ok])
            res = _map(knots, values, xs_p[ok]) - c[ok]
            sigma = max(1.4826 * np.median(np.abs(res - np.median(res))), 1e-4)
            bad = np.flatnonzero(mine)[np.flatnonzero(ok)[np.abs(res) > max(5 * sigma, outlier)]]
            keep[bad] = False
            g = max(gate, 6 * sigma) if it < 2 else gate
        all_knots.append(knots)
        all_values.append(values)
        sizes.append(knots.size)
    knots, values = np.concatenate(all_knots), np.concatenate(all_values)
    m_hat = np.empty(n)
    for q in range(len(kept)):
        mine = piece_of == q
        m_hat[mine] = _piece_map(all_knots[q], all_values[q], x[mine])
    g = gate
    ids, c = _nearest(m_hat, rails, reg, g)
    ids = np.where(keep, ids, -1)
    c = np.where(keep, c, np.nan)
    ok = ids >= 0
    matched = int(ok.sum())
    res = m_hat - c
    if matched < min_matched:
        raise LineError(f"{where}: cannot register: too few joints matched ({matched} of {n} detected, at least "
                        f"{min_matched} needed)")
    if matched < min_share * n:
        raise LineError(f"{where}: cannot register: only {matched} of {n} detected joints match the line's "
                        f"registry (at least {min_share:.0%}; a record from another line?)")
    rms = float(np.sqrt(np.mean(res[ok] ** 2)))
    worst = float(np.max(np.abs(res[ok])))
    if rms > max_rms:
        raise LineError(f"{where}: cannot register: residual {rms * 1e3:.1f} mm RMS over {matched} joints "
                        f"(at most {max_rms * 1e3:g} mm)")
    lo, hi = m_hat.min() - 0.5 * g, m_hat.max() + 0.5 * g
    in_span = sum(int(np.count_nonzero((chain >= lo) & (chain <= hi))) for chain, _ in reg.values())
    table = pd.DataFrame({"index": det.index.to_numpy(), "rail": rails, "x": x, "chainage": m_hat,
                          "joint_id": ids, "registry_chainage": c, "residual": res})
    spans = [(k[-1] - k[0], v[-1] - v[0]) for k, v in zip(all_knots, all_values) if k.size > 1]
    scale = float(sum(dv for _, dv in spans) / sum(dk for dk, _ in spans)) if spans else 1.0
    return Registration(knots=knots, values=values, matches=table, missed=max(0, in_span - matched), rms=rms,
                        worst=worst, scale=scale, offset=float(values[0] - knots[0]), breaks=breaks_out,
                        sizes=tuple(sizes))


def _map(knots, values, x):
    if knots.size == 1:
        return values[0] + (x - knots[0])
    return _hat(x, knots) @ values if x.size else np.zeros(0)


def register_pass(estimate, line_or_registry, **options) -> Registration:
    """Register an estimate's joints to a line (:class:`maglevsim.line.Line`) or a registry table.

    Parameters
    ----------
    estimate : maglevsim.monitoring.Estimate
    line_or_registry : Line or DataFrame
        A line (its :attr:`~maglevsim.line.Line.joints`) or a table with ``joint_id``, ``rail``,
        ``chainage``.
    **options : dict
        Of :func:`register_joints`.

    Returns
    -------
    Registration
    """
    registry = line_or_registry if isinstance(line_or_registry, pd.DataFrame) else line_or_registry.joints
    return register_joints(detections_of(estimate), registry, **{"breaks": stops_of(estimate), **options})


def build_registry(passes: list[pd.DataFrame], *, min_share: float = 0.5, merge: float = 1.0,
                   margin: float = 30.0, **options) -> pd.DataFrame:
    """A joint registry learned from passes over a line that has none (module docstring).

    Parameters
    ----------
    passes : list of DataFrame
        Each pass's detections (``rail``, ``x`` [m], odometer positions).
    min_share : float
        Smallest share of the passes a landmark must be seen in.
    merge : float, [m]
        A detection no landmark explains becomes one only this far from every landmark of its rail.
    margin : float, [m]
        A pass counts for the landmarks up to this far beyond its first and last joint.
    **options : dict
        Of :func:`register_joints`.

    Returns
    -------
    DataFrame
        ``joint_id``, ``rail``, ``chainage`` [m] (mean odometer position over its matches),
        ``chainage_std`` [m] (the scatter of the passes' positions of it), ``passes`` (how many passes
        saw it).
    """
    if not passes:
        raise LineError("build_registry: no passes")
    first = passes[0].reset_index(drop=True)
    land = pd.DataFrame({"joint_id": np.arange(1, len(first) + 1), "rail": first["rail"].to_numpy(str),
                         "chainage": first["x"].to_numpy(float)})
    for grow in (True, False, False):
        chain = land["chainage"].to_numpy(float)
        inverse = [[] for _ in range(len(land))]
        seen = {int(j): 0 for j in land["joint_id"]}
        for det in passes:
            try:
                r = register_joints(det, land, min_share=0.0, **options)
            except LineError:
                continue
            # where the pass puts each landmark in its own odometer positions: m^-1(F)
            # (linear beyond the pass's first and last joints, so landmarks near a pass's ends
            # average over every pass too)
            lo, hi = r.values.min() - margin, r.values.max() + margin
            covered = (chain >= lo) & (chain <= hi)
            xi = r.position(chain)
            for k in np.flatnonzero(covered):
                inverse[k].append(float(xi[k]))
            for j in r.matches.loc[r.matches["joint_id"] >= 0, "joint_id"]:
                seen[int(j)] += 1
            if grow:
                # detections no landmark explains become landmarks of their own
                new = r.matches[r.matches["joint_id"] < 0]
                for rail, c in zip(new["rail"], new["chainage"]):
                    same = land["rail"].to_numpy(str) == rail
                    if same.any() and np.min(np.abs(chain[same] - c)) < merge:
                        continue
                    next_id = int(land["joint_id"].max()) + 1
                    land = pd.concat([land, pd.DataFrame({"joint_id": [next_id], "rail": [rail], "chainage": [c]})],
                                     ignore_index=True)
                    chain = np.append(chain, c)
                    inverse.append([])
                    seen[next_id] = 1
        # the odometers' errors average out over passes: the landmark at the mean of m_i^-1
        if not grow:
            # (after the landmarks are complete, so every landmark averages over the same passes)
            land = land.assign(chainage=[np.mean(v) if v else c for v, c in zip(inverse, chain)])
        spread = [float(np.std(v)) if v else np.nan for v in inverse]
        if grow and len(passes) >= 3:
            # a landmark seen once is an extra detection
            kept = np.array([seen[int(j)] >= 2 for j in land["joint_id"]])
            land = land[kept].reset_index(drop=True)
            spread = [sd for sd, k in zip(spread, kept) if k]
    need = min_share * len(passes)
    rows = [(int(j), rail, float(c), sd, seen[int(j)])
            for j, rail, c, sd in zip(land["joint_id"], land["rail"], land["chainage"], spread) if seen[int(j)] >= need]
    out = pd.DataFrame(rows, columns=["joint_id", "rail", "chainage", "chainage_std", "passes"])
    return out.sort_values(["chainage", "rail"]).reset_index(drop=True)
