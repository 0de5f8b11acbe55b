"""Motion hypotheses: what the action commands, when it is reached, in which frame and encoding.

Every hypothesis predicts, for each action row ``t``, a target from the states (or the joints)
and is scored by how well the stored action explains it (:mod:`xembody.interchange.audit.fit`):

- ``ee_delta``, frame ``base`` or ``tool``, lag ``k``: the motion from pose ``t + k - 1`` to pose
  ``t + k``: translation ``p[b] - p[a]`` (tool: ``R[a]^T (p[b] - p[a])``), rotation
  ``R[b] R[a]^T`` (tool: ``R[a]^T R[b]``);
- ``ee_absolute``, lag ``k``: pose ``t + k``;
- ``joint_motion`` (a joint delta, or a velocity: the same up to the rate), ``joint_absolute``.

Translations are fitted per dimension (units, fixed scales and statistics normalizations are all
affine). A rotation is compared in rotation space: the stored values decoded in each
representation and unit against the predicted rotation, by angle. Deltas in a 3-value
representation whose encoding is smooth near the identity (rotation vectors, Tait-Bryan angles)
are also fitted per dimension, which finds degrees, fixed scales and normalizations.

The search runs on a sample of the episodes (:data:`SEARCH_ROWS` rows); combinations whose
translation residual is :data:`PRUNE_RATIO` times the best residual are not given a rotation
test (their translation residual stands for their residual: a lower bound, so a pruned value can
only look closer to the winner than it is), nor are those whose translation residual alone is
above :data:`HOPELESS`. The best residual is first the best translation's, then, when the best
tested residual with its rotation is larger, that one's (:meth:`Search.end_effector`).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from functools import cached_property

import numpy as np

from xembody.interchange.audit.fit import (
    BAD_SIGN,
    Fit,
    affine_residual,
    affine_residuals,
    relative_residuals,
)
from xembody.normalize.rotations import (
    ANGLE_UNITS,
    EULER_ORDERS,
    ROTATION_SIZES,
    decode_rotation,
    encode_rotation,
)

LAGS: tuple[int, ...] = (0, 1, 2, 3)
#: The kind of :meth:`Search.translations`' competitors that read the state's columns as plain
#: coordinates (joint positions inside the state), not as a pose.
PLAIN = "state_columns"
#: Representations whose small-rotation encoding is smooth (fitted per dimension for deltas).
AFFINE_ROTATIONS: tuple[str, ...] = (
    "rotvec",
    *(f"euler_{o}_{kind}" for o in EULER_ORDERS if len(set(o)) == 3
      for kind in ("extrinsic", "intrinsic")),
)  # fmt: skip
SEARCH_ROWS = 3000
PRUNE_RATIO = 100.0
#: A translation residual above this cannot be part of an answer (the decision rule's medium
#: limit): no rotation test is spent on it.
HOPELESS = 0.3
#: Taps of :meth:`Search.tracking`: transition ``m`` answers action rows ``m + 1 - d``, i.e.
#: the action of lag ``d``.
TRACKING_TAPS: tuple[int, ...] = (0, 1, 2, 3, 4, 5)
#: A tap carries the response when its weight is at least this share of the largest one.
TRACKING_ONSET = 0.2
#: Smallest RMS rotation (rad) a rotation test needs.
MIN_ROTATION = 1e-5
#: Smallest RMS translation, relative to the positions' RMS magnitude, a translation test needs.
MIN_TRANSLATION = 1e-6


@dataclass(frozen=True, eq=False)
class Timeline:
    """Row and pose bookkeeping of episodes of ``lengths`` steps, concatenated."""

    lengths: np.ndarray

    @cached_property
    def pose_offset(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths)[:-1]]).astype(np.int64)

    @cached_property
    def trans_offset(self) -> np.ndarray:
        return np.concatenate([[0], np.cumsum(self.lengths - 1)[:-1]]).astype(np.int64)

    @cached_property
    def row_episode(self) -> np.ndarray:
        return np.repeat(np.arange(len(self.lengths)), self.lengths)

    @cached_property
    def row_t(self) -> np.ndarray:
        return np.arange(int(self.lengths.sum())) - self.pose_offset[self.row_episode]

    @cached_property
    def transitions(self) -> tuple[np.ndarray, np.ndarray]:
        """Pose indices ``(a, b)`` of every transition ``a -> a + 1`` inside an episode."""
        e = np.repeat(np.arange(len(self.lengths)), self.lengths - 1)
        m = np.arange(int((self.lengths - 1).sum())) - self.trans_offset[e]
        a = self.pose_offset[e] + m
        return a, a + 1

    def delta(self, lag: int) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, transitions)``: action rows whose lagged transition exists, and its index."""
        m = self.row_t + lag - 1
        T = self.lengths[self.row_episode]
        ok = (m >= 0) & (m <= T - 2)
        rows = np.flatnonzero(ok)
        return rows, self.trans_offset[self.row_episode[rows]] + m[rows]

    def absolute(self, lag: int) -> tuple[np.ndarray, np.ndarray]:
        """``(rows, poses)``: action rows whose lagged pose exists, and its index."""
        target = self.row_t + lag
        ok = target <= self.lengths[self.row_episode] - 1
        rows = np.flatnonzero(ok)
        return rows, self.pose_offset[self.row_episode[rows]] + target[rows]


@dataclass(frozen=True, eq=False)
class StateCandidate:
    """One reading of the state's rotation columns: ``rotation`` (a representation, or ``fk``),
    its ``unit``, the rotations ``R  # (P, 3, 3)`` it gives and ``index``, the state column the
    rotation starts at (None for ``fk``)."""

    rotation: str
    unit: str
    R: np.ndarray
    index: int | None = 3

    @property
    def label(self) -> str:
        angles = self.rotation == "rotvec" or self.rotation.startswith("euler_")
        return f"{self.rotation} ({self.unit})" if angles else self.rotation


@dataclass(frozen=True)
class Hypothesis:
    """One combination tested, with its residuals (NaN: not tested by the data)."""

    kind: str
    lag: int
    frame: str | None = None
    state: int | None = None
    #: the state column the position block starts at (None: no state, or a joint kind)
    position_index: int | None = None
    translation_index: int | None = None
    rotation_index: int | None = None
    rotation: str | None = None
    #: ``rad``/``deg`` for a rotation compared as stored; ``affine`` for a per-dimension fit
    rotation_unit: str | None = None
    joints_index: int | None = None
    r_translation: float = float("nan")
    r_rotation: float = float("nan")
    r_joints: float = float("nan")
    translation_fit: Fit | None = field(default=None, compare=False)
    rotation_fit: Fit | None = field(default=None, compare=False)
    joints_fit: Fit | None = field(default=None, compare=False)
    pruned: bool = False
    #: the motion follows the action through a delay (:meth:`Search.tracking`)
    tracking: bool = False
    #: the largest of the tested residuals (NaN: nothing tested); set on construction
    residual: float = field(default=float("nan"), init=False, compare=False)

    def __post_init__(self) -> None:
        parts = [r for r in (self.r_translation, self.r_rotation, self.r_joints) if np.isfinite(r)]
        object.__setattr__(self, "residual", max(parts) if parts else float("nan"))


def state_candidates(
    rotation_values: np.ndarray | None, forward: np.ndarray | None = None, index: int = 3
) -> list[StateCandidate]:
    """Every reading of the state's rotation block ``(P, n)`` (its first columns, the state's
    columns from ``index``) that its values allow.

    A block of 4 is read as quaternions only when every row has unit norm, 6 as a 6-D rotation
    only when its two rows are unit and orthogonal, 9 as a matrix only when orthonormal; 3 values
    as any Euler sequence or rotation vector, in radians (unless a value exceeds ``4 pi``) or in
    degrees. ``forward``: rotations from forward kinematics, the only candidate when given.
    """
    if forward is not None:
        return [StateCandidate("fk", "rad", forward, None)]
    if rotation_values is None:
        return []
    v = np.asarray(rotation_values, np.float64)
    out: list[StateCandidate] = []
    for rep in valid_representations(v):
        units = ("rad", "deg") if rep == "rotvec" or rep.startswith("euler_") else ("rad",)
        for unit in units:
            if unit == "rad" and np.max(np.abs(v[:, : ROTATION_SIZES[rep]])) > 4 * np.pi:
                continue
            R = decode_rotation(v[:, : ROTATION_SIZES[rep]], rep, unit)
            out.append(StateCandidate(rep, unit, R, index))
    return out


def valid_representations(block: np.ndarray) -> list[str]:
    """Representations whose size fits ``block  # (N, n)`` (its first columns) and whose
    constraints every row meets."""
    n = block.shape[1]
    reps: list[str] = []
    if n >= 9:
        M = block[:, :9].reshape(-1, 3, 3)
        if np.allclose(M @ np.swapaxes(M, -1, -2), np.eye(3), atol=1e-3):
            reps.append("matrix")
    if n >= 6 and "matrix" not in reps:  # a matrix's first two rows are a valid 6-D rotation
        a, b = block[:, :3], block[:, 3:6]
        unit = np.abs(np.linalg.norm(a, axis=1) - 1) < 1e-3
        unit &= np.abs(np.linalg.norm(b, axis=1) - 1) < 1e-3
        if np.all(unit) and np.all(np.abs(np.sum(a * b, axis=1)) < 1e-3):
            reps.append("rot6d")
    if n >= 4 and np.all(np.abs(np.linalg.norm(block[:, :4], axis=1) - 1) < 1e-3):
        reps += ["quat_xyzw", "quat_wxyz"]
    if n >= 3:
        reps += [r for r, size in ROTATION_SIZES.items() if size == 3]
    return reps


def rotation_distance(Ra: np.ndarray, Rb: np.ndarray) -> np.ndarray:
    """Angles (rad) between rotations ``(..., 3, 3)`` (broadcast):
    ``2 asin(||Ra - Rb||_F / sqrt(8))``."""
    diff = np.asarray(Ra) - np.asarray(Rb)
    d = np.sqrt(np.sum(diff * diff, axis=(-2, -1)))
    return 2 * np.arcsin(np.clip(d / np.sqrt(8.0), 0.0, 1.0))


class Search:
    """The hypothesis search over one sample of episodes (module docstring)."""

    def __init__(
        self,
        timeline: Timeline,
        action: np.ndarray,
        positions: np.ndarray | None,
        states: Sequence[StateCandidate],
        joints: np.ndarray | None,
        position_index: int | None = None,
        coordinates: np.ndarray | None = None,
    ) -> None:
        self.timeline = timeline
        self.action = np.asarray(action, np.float64)
        self.positions = positions
        self.coordinates = coordinates
        self.states = list(states)
        self.joints = joints
        self.position_index = position_index
        self._decoded: dict[tuple[str, str, int], np.ndarray | None] = {}
        self._deltas: dict[str, np.ndarray] = {}
        self._encoded: dict[tuple[str, str], tuple[np.ndarray, np.ndarray]] = {}
        self._R = np.stack([c.R for c in self.states]) if self.states else np.zeros((0, 0, 3, 3))

    # --- end-effector -------------------------------------------------------------------------

    def end_effector(self) -> list[Hypothesis]:
        """Every end-effector hypothesis (empty without positions): the rotation tests of the
        combinations near the best translation, then again near the best tested residual when
        that is larger (a pruned combination's translation residual is a lower bound of its
        residual, which must not beat a tested one)."""
        combos = self.translations()
        tested = [h.r_translation for h in combos if np.isfinite(h.r_translation)]
        best = min(tested) if tested else float("nan")
        out = self.rotations(combos, best)
        full = best_full(out)
        if any(prunable(h.r_translation, best) != prunable(h.r_translation, full) for h in combos):
            out = self.rotations(combos, full)
        return out

    def _moved(self) -> tuple[np.ndarray, np.ndarray, float] | None:
        """``(positions, dp, min_t)``: the state's positions, their change over every transition
        and the smallest translation variation a fit accepts (:data:`MIN_TRANSLATION` of the
        positions' RMS); None without positions or with fewer than 3 action columns."""
        if self.positions is None or self.action.shape[1] < 3:
            return None
        p = self.positions
        a_idx, b_idx = self.timeline.transitions
        min_t = MIN_TRANSLATION * float(np.sqrt(np.mean(np.sum(p * p, axis=1)))) + 1e-12
        return p, p[b_idx] - p[a_idx], min_t

    def translations(self) -> list[Hypothesis]:
        """The translation fits of every (kind, lag, frame, action column) combination, before
        any rotation test (tool-frame ones: one per reading of the state's rotation)."""
        moved = self._moved()
        if moved is None:
            return []
        p, dp, min_t = moved
        a_idx = self.timeline.transitions[0]
        starts = [i for i in (0, 1) if i + 3 <= self.action.shape[1]]
        at = self.position_index
        combos: list[Hypothesis] = []
        for lag in LAGS:
            rows, tr = self.timeline.delta(lag)
            for i in starts:
                X = self.action[rows, i : i + 3]
                fit = affine_residual(X, dp[tr], min_variation=min_t)
                combos.append(Hypothesis("ee_delta", lag, "base", None, at, i,
                                         r_translation=fit.residual, translation_fit=fit))  # fmt: skip
                if self.states:  # tool frame: one target per reading of the state's rotation
                    local = np.einsum("knji,nj->kni", self._R[:, a_idx[tr]], dp[tr])
                    fits = affine_residuals(X, local, min_variation=min_t)
                    combos += [
                        Hypothesis("ee_delta", lag, "tool", s, at, i,
                                   r_translation=float(fits.residual[s]), translation_fit=fits[s])
                        for s in range(len(self.states))
                    ]  # fmt: skip
            rows, poses = self.timeline.absolute(lag)
            for i in starts:
                fit = affine_residual(self.action[rows, i : i + 3], p[poses], min_variation=min_t)
                combos.append(Hypothesis("ee_absolute", lag, None, None, at, i,
                                         r_translation=fit.residual, translation_fit=fit))  # fmt: skip
        return combos + self._plain_columns(dp, min_t)

    def _plain_columns(self, dp: np.ndarray, min_t: float) -> list[Hypothesis]:
        """:data:`PLAIN` hypotheses: the action is the per-step change (frame ``delta``) or the
        values (``absolute``) of the position block and of the :attr:`coordinates` after it,
        column by column, as joint positions held in the state would be. Their translation is
        the base-frame (absolute) fit; their "rotation" fits the three action columns after the
        translation to the three state columns after the position, affinely per column (with
        fewer than three there, moving action columns are left unexplained: :data:`BAD_SIGN`)."""
        assert self.positions is not None
        out: list[Hypothesis] = []
        C = self.coordinates
        a_idx, b_idx = self.timeline.transitions
        for lag in LAGS:
            for i in (i for i in (0, 1) if i + 3 <= self.action.shape[1]):
                j = i + 3
                for frame in ("delta", "absolute"):
                    if frame == "delta":
                        rows, tr = self.timeline.delta(lag)
                        target = dp[tr]
                        other = None if C is None else (C[b_idx] - C[a_idx])[tr]
                    else:
                        rows, poses = self.timeline.absolute(lag)
                        target = self.positions[poses]
                        other = None if C is None else C[poses]
                    t = affine_residual(self.action[rows, i:j], target, min_variation=min_t)
                    r = float("nan")
                    if j + 3 <= self.action.shape[1]:
                        rest = self.action[rows, j : j + 3]
                        if other is not None:
                            r = affine_residual(rest, other, min_variation=1e-12).residual
                        elif len(rest) and bool(np.any(np.ptp(rest, axis=0) > 0)):
                            r = BAD_SIGN  # moving action columns with no state columns to follow
                    out.append(Hypothesis(PLAIN, lag, frame, None, self.position_index, i,
                                          r_translation=t.residual, r_rotation=r))  # fmt: skip
        return out

    def rotations(self, combos: list[Hypothesis], best: float | None = None) -> list[Hypothesis]:
        """The rotation hypotheses of the translation ``combos`` (:meth:`translations`) that
        survive the pruning against ``best``, the smallest translation residual of the search
        (default: of ``combos``); the pruned ones are kept, marked."""
        if best is None:
            tested = [h.r_translation for h in combos if np.isfinite(h.r_translation)]
            best = min(tested) if tested else float("nan")
        out: list[Hypothesis] = []
        groups: dict[tuple[object, ...], list[Hypothesis]] = {}
        for h in combos:
            if h.kind == PLAIN:
                out.append(h)
                continue
            if prunable(h.r_translation, best):
                out.append(amend(h, pruned=True))
                continue
            groups.setdefault((h.kind, h.lag, h.frame, h.translation_index), []).append(h)
        for group in groups.values():
            out += self._rotations(group)
        return out

    def _rotations(self, group: list[Hypothesis]) -> list[Hypothesis]:
        """The rotation hypotheses of surviving combinations that differ only in the reading of
        the state's rotation (a tool frame's: one each), or of one combination for every reading
        at once, tested together."""
        h0 = group[0]
        j = int(h0.translation_index or 0) + 3
        width = self.action.shape[1] - j
        if width < 3 or not self.states:
            return list(group)
        reps = valid_representations(self.action[:, j:])
        if h0.state is None:
            states = np.arange(len(self.states))
            owners = [h0] * len(states)
        else:
            states = np.array([int(h.state) for h in group])  # type: ignore[arg-type]
            owners = group
        if h0.kind == "ee_delta":
            rows, tr = self.timeline.delta(h0.lag)
            target = self._delta(str(h0.frame))[states][:, tr]  # (K, N, 3, 3)
            norm = np.sqrt(np.mean(rotation_distance(target, np.eye(3)) ** 2, axis=1))
        else:
            rows, poses = self.timeline.absolute(h0.lag)
            target = self._R[states][:, poses]
            norm = np.ones(len(states))
        tested = norm >= MIN_ROTATION
        out: list[Hypothesis] = []
        for rep in reps:
            units = ("rad", "deg") if rep == "rotvec" or rep.startswith("euler_") else ("rad",)
            for unit in units:
                decoded = self._decode(rep, unit, j)
                if decoded is None:
                    continue
                err = rotation_distance(target, decoded[rows][None])
                r = np.where(tested, relative_residuals(err, np.where(tested, norm, 1.0)), np.nan)
                out += [amend(owners[k], state=int(s), rotation_index=j, rotation=rep,
                              rotation_unit=unit, r_rotation=float(r[k]))
                        for k, s in enumerate(states)]  # fmt: skip
            if h0.kind == "ee_delta" and rep in AFFINE_ROTATIONS:
                E = self._encode(str(h0.frame), rep, states)[:, tr]
                fits = affine_residuals(self.action[rows, j : j + 3], E, min_variation=MIN_ROTATION,
                                        angles=True, scales=norm)  # fmt: skip
                out += [amend(owners[k], state=int(s), rotation_index=j, rotation=rep,
                              rotation_unit="affine", r_rotation=float(fits.residual[k]),
                              rotation_fit=fits[k]) for k, s in enumerate(states)]  # fmt: skip
        return out

    def _delta(self, frame: str) -> np.ndarray:
        """Every reading's rotation of every transition ``(K, transitions, 3, 3)`` in ``frame``."""
        if frame not in self._deltas:
            a, b = self.timeline.transitions
            Ra, Rb = self._R[:, a], self._R[:, b]
            if frame == "base":
                self._deltas[frame] = Rb @ np.swapaxes(Ra, -1, -2)
            else:
                self._deltas[frame] = np.swapaxes(Ra, -1, -2) @ Rb
        return self._deltas[frame]

    def _encode(self, frame: str, rep: str, states: np.ndarray) -> np.ndarray:
        """The ``states`` readings' rotation of every transition in ``frame``, encoded in
        ``rep`` (radians): ``(len(states), transitions, 3)``; computed once per reading."""
        key = (frame, rep)
        if key not in self._encoded:
            shape = (len(self.states), int((self.timeline.lengths - 1).sum()), 3)
            self._encoded[key] = (np.zeros(shape), np.zeros(len(self.states), dtype=bool))
        cache, done = self._encoded[key]
        todo = np.unique(states[~done[states]])
        if todo.size:
            D = self._delta(frame)[todo]
            flat = encode_rotation(D.reshape(-1, 3, 3), rep, "rad")
            cache[todo] = flat.reshape(*D.shape[:2], flat.shape[-1])
            done[todo] = True
        return cache[states]

    def _decode(self, rep: str, unit: str, j: int) -> np.ndarray | None:
        key = (rep, unit, j)
        if key not in self._decoded:
            values = self.action[:, j : j + ROTATION_SIZES[rep]]
            big = unit == "rad" and np.max(np.abs(values)) > 4 * np.pi * (rep != "matrix")
            self._decoded[key] = None if big else decode_rotation(values, rep, unit)
        return self._decoded[key]

    # --- commands reached with a delay -----------------------------------------------------

    def tracking(self) -> list[Hypothesis]:
        """End-effector delta hypotheses for commands a controller reaches over several steps.

        The position change of transition ``m`` is fitted as a short causal filter of the
        actions (taps :data:`TRACKING_TAPS`: action rows ``m + 1 - d``), per dimension with an
        offset: a tracked command spreads over a few transitions. The fit's steady-state gain
        (the taps' sum) is the translation scale, the first tap that carries the response (at
        least :data:`TRACKING_ONSET` of the largest) is the lag. Rotations are not tested this way.
        """
        moved = self._moved()
        if moved is None:
            return []
        _, dp, min_t = moved
        a_idx = self.timeline.transitions[0]
        out: list[Hypothesis] = []
        for i in (0, 1):
            if i + 3 > self.action.shape[1]:
                continue
            Z = self._taps(self.action[:, i : i + 3])  # (M, 3, taps)
            targets = [("base", None, dp)] + [
                ("tool", s, np.einsum("nji,nj->ni", self._R[s, a_idx], dp))
                for s in range(len(self.states))
            ]
            for frame, state, target in targets:
                fit, lag = _filter_fit(Z, target, min_t)
                out.append(Hypothesis("ee_delta", lag, frame, state, self.position_index, i,
                                      r_translation=fit.residual, translation_fit=fit,
                                      tracking=True))  # fmt: skip
        return out

    def _taps(self, X: np.ndarray) -> np.ndarray:
        """For every transition ``m``, the action rows ``m + 1 - d`` (d in TRACKING_TAPS) of
        ``X  # (rows, 3)``, zero outside the episode: ``(transitions, 3, taps)``."""
        tl = self.timeline
        a_idx, _ = tl.transitions
        episode = tl.row_episode[a_idx]
        local = a_idx - tl.pose_offset[episode]
        out = np.zeros((len(a_idx), X.shape[1], len(TRACKING_TAPS)))
        for j, d in enumerate(TRACKING_TAPS):
            t = local + 1 - d
            ok = (t >= 0) & (t < tl.lengths[episode])
            out[ok, :, j] = X[tl.pose_offset[episode[ok]] + t[ok]]
        return out

    # --- joints ---------------------------------------------------------------------------------

    def joint(self) -> list[Hypothesis]:
        """Joint delta/velocity (``joint_motion``) and absolute hypotheses (empty without joints)."""
        if self.joints is None:
            return []
        q = self.joints
        n = q.shape[1]
        a_idx, b_idx = self.timeline.transitions
        dq = q[b_idx] - q[a_idx]
        out: list[Hypothesis] = []
        for start in (0, 1):
            if start + n > self.action.shape[1]:
                continue
            for lag in LAGS:
                rows, tr = self.timeline.delta(lag)
                fit = affine_residual(self.action[rows, start : start + n], dq[tr],
                                      min_variation=1e-9)  # fmt: skip
                out.append(Hypothesis("joint_motion", lag, joints_index=start,
                                      r_joints=fit.residual, joints_fit=fit))  # fmt: skip
                rows, poses = self.timeline.absolute(lag)
                fit = affine_residual(self.action[rows, start : start + n], q[poses],
                                      min_variation=1e-9)  # fmt: skip
                out.append(Hypothesis("joint_absolute", lag, joints_index=start,
                                      r_joints=fit.residual, joints_fit=fit))  # fmt: skip
        return out


def _filter_fit(Z: np.ndarray, target: np.ndarray, min_variation: float) -> tuple[Fit, int]:
    """Per-dimension least squares of ``target  # (M, 3)`` on the taps ``Z  # (M, 3, taps)`` and
    an offset; returns the fit (``alpha``: the steady-state gain per dimension) and the lag."""
    from xembody.interchange.audit.fit import variation

    scale = variation(target)
    if len(target) < 2 * Z.shape[2] or scale < min_variation:
        return Fit(np.ones(3), np.zeros(3), float("nan")), 1
    weights = np.zeros((3, Z.shape[2]))
    beta = np.zeros(3)
    pred = np.zeros_like(target)
    for c in range(3):
        A = np.concatenate([Z[:, c, :], np.ones((len(Z), 1))], axis=1)
        sol, *_ = np.linalg.lstsq(A, target[:, c], rcond=None)
        weights[c], beta[c] = sol[:-1], sol[-1]
        pred[:, c] = A @ sol
    gain = weights.sum(axis=1)
    residual = relative_residuals(np.linalg.norm(target - pred, axis=1)[None], np.array([scale]))
    r = float(residual[0])
    spread = target.std(axis=0)
    if np.any((gain <= 0) & (spread > 1e-3 * spread.max())):
        r += BAD_SIGN
    share = np.abs(weights).sum(axis=0)
    onset = int(np.argmax(share >= TRACKING_ONSET * share.max()))
    return Fit(gain, beta, r), TRACKING_TAPS[onset]


def best_full(hypotheses: Sequence[Hypothesis]) -> float:
    """The smallest residual of the tested (not pruned) end-effector hypotheses (NaN: none)."""
    tested = [
        h.residual
        for h in hypotheses
        if not h.pruned and h.kind in ("ee_delta", "ee_absolute") and np.isfinite(h.residual)
    ]
    return min(tested) if tested else float("nan")


def prunable(r_translation: float, best: float) -> bool:
    """A combination whose translation residual is no part of an answer next to ``best`` (the
    search's smallest): above :data:`HOPELESS`, or :data:`PRUNE_RATIO` times ``best``."""
    if not np.isfinite(best):
        return False
    return bool(r_translation > HOPELESS or r_translation > PRUNE_RATIO * max(best, 1e-9))


def amend(h: Hypothesis, **changes: object) -> Hypothesis:
    """``dataclasses.replace`` for the many hypotheses of a search (no re-validation: the
    changes are fields of the same types), the residual recomputed."""
    new = object.__new__(Hypothesis)
    new.__dict__.update(h.__dict__)
    new.__dict__.update(changes)
    new.__post_init__()
    return new


__all__ = [
    "AFFINE_ROTATIONS",
    "ANGLE_UNITS",
    "LAGS",
    "PLAIN",
    "Hypothesis",
    "Search",
    "StateCandidate",
    "Timeline",
    "amend",
    "best_full",
    "prunable",
    "rotation_distance",
    "state_candidates",
    "valid_representations",
]
