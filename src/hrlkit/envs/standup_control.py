"""Hand-structured controllers for StandUp: a phase schedule of PD targets, and its rollout."""

from __future__ import annotations

import json
from collections.abc import Callable
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Protocol

import mujoco
import numpy as np

from hrlkit.envs.standup import StandUp
from hrlkit.errors import ConfigError
from hrlkit.runner.safeio import write_json


@dataclass(frozen=True)
class PhasePD:
    """A torque schedule: PD control towards a fixed (hip, knee) target per phase.

    Phase ``i`` runs from ``ends[i-1]`` (0 for the first) to ``ends[i]`` seconds; the last phase,
    after ``ends[-1]``, holds the last target with a balance term added to the hip target::

        a = clip(kp · (q* − q) − kd · q̇, −1, 1),   q = (θ1, θ2), q* = targets[i]
        last phase: q*_hip += balance[0] · θ0 + balance[1] · θ̇0

    ``a`` is the normalised action (hip, knee) of :class:`StandUp`, so ``kp`` is in 1/rad and
    ``kd`` in s/rad. Because the torque is held for a whole control step, ``kd`` must stay small
    (kd · limit · Δt / I ≲ 1 with the shank's tiny inertia when the foot is in the air).
    """

    ends: tuple[float, ...]
    targets: tuple[tuple[float, float], ...]
    kp: float
    kd: float
    balance: tuple[float, float]

    def __post_init__(self) -> None:
        if len(self.targets) != len(self.ends) + 1:
            raise ConfigError(
                f"PhasePD needs one target per phase: {len(self.ends)} ends give "
                f"{len(self.ends) + 1} phases, got {len(self.targets)} targets"
            )
        if any(b <= a for a, b in zip((0.0, *self.ends), self.ends, strict=False)):
            raise ConfigError(f"PhasePD ends must increase from 0, got {self.ends}")

    def action(self, obs: np.ndarray, t: float) -> np.ndarray:
        """The normalised torques at time ``t`` (s) for observation ``obs`` of StandUp."""
        phase = int(np.searchsorted(self.ends, t, side="right"))
        target = np.array(self.targets[phase], dtype=np.float64)
        if phase == len(self.ends):
            target[0] += self.balance[0] * obs[0] + self.balance[1] * obs[3]
        return np.clip(self.kp * (target - obs[1:3]) - self.kd * obs[4:6], -1.0, 1.0)

    def policy(self) -> Callable[[np.ndarray, dict], np.ndarray]:
        """The schedule as a closed-loop policy of (obs, info), for :func:`rollout`."""
        return lambda obs, info: self.action(obs, info["time"])

    def save(self, path: Path) -> None:
        """Write the schedule as JSON."""
        write_json(Path(path), asdict(self))

    @classmethod
    def load(cls, path: Path) -> PhasePD:
        """Read a schedule written by :meth:`save`."""
        raw = json.loads(path.read_text())
        return cls(
            ends=tuple(raw["ends"]),
            targets=tuple(tuple(t) for t in raw["targets"]),
            kp=raw["kp"],
            kd=raw["kd"],
            balance=tuple(raw["balance"]),
        )


@dataclass(frozen=True)
class Rollout:
    """The outcome of one controlled episode of StandUp.

    ``qpos`` (steps + 1, 5) is the simulator's generalised position (root x, root z, θ0, knee,
    hip) at the start and after every control step, when recorded.
    """

    success: bool
    fallen: bool
    steps: int
    max_height_lifted: float
    max_standing_time: float
    max_upright: float
    qpos: np.ndarray | None = None


class Controller(Protocol):
    """Anything that makes a fresh closed-loop StandUp policy of (obs, info)."""

    def policy(self) -> Callable[[np.ndarray, dict], np.ndarray]: ...


def upright_score(obs: np.ndarray, info: dict) -> float:
    """How close to standing still, in [0, 1]: (Y / L) · exp(−θm² / 0.1 − ‖θ̇‖² / 4)."""
    still = float(np.exp(-(info["theta_m"] ** 2) / 0.1 - np.sum(obs[3:6] ** 2) / 4.0))
    return min(info["Y"] / info["L"], 1.0) * still


def rollout(
    env: StandUp,
    controller: Controller,
    seed: int | None = None,
    max_steps: int = 300,
    record: bool = False,
) -> Rollout:
    """Reset ``env`` with ``seed`` and run ``controller`` for at most ``max_steps`` steps."""
    obs, info = env.reset(seed=seed)
    policy = controller.policy()
    qpos = [env.data.qpos.copy()] if record else []
    best_y = best_stand = best_upright = 0.0
    steps = 0
    while steps < max_steps:
        obs, _, terminated, _, info = env.step(policy(obs, info))
        steps += 1
        if record:
            qpos.append(env.data.qpos.copy())
        if info["lifted"] and not info["fallen"]:
            best_y = max(best_y, min(info["Y"], env.L))
            if info["contact"]["foot"]:
                best_upright = max(best_upright, upright_score(obs, info))
        best_stand = max(best_stand, info["standing_time"])
        if terminated:
            break
    return Rollout(
        bool(info["standing"]),
        bool(info["fallen"]),
        steps,
        best_y,
        best_stand,
        best_upright,
        np.array(qpos) if record else None,
    )


#: Phases of :class:`TriggeredPD`, in order.
TRIGGERED_PHASES = ("wind", "fold", "extend", "unfold", "balance")


@dataclass(frozen=True)
class TriggeredPD:
    """A stand-up controller whose phases are triggered by the state, not only by the clock.

    Five phases, each a PD law ``a = clip(kp · (q* − q) − kd · q̇, −1, 1)`` on q = (θ1, θ2)
    except *fold*, which applies full flexion torque (+1, +1):

    ====== ======================================== =====================================
    phase  target q* (hip, knee)                    leaves when
    ====== ======================================== =====================================
    wind   ``wind_target`` (swing back: momentum)   t ≥ ``wind_time``
    fold   — (full flexion, rocks onto the foot)    ``fold_min_time`` s in the fold and
                                                    θ̇0 > 0 and θ0 > ``fold_exit_pitch``
    extend ``extend_target`` (knee out, trunk in)   θ2 < ``extend_exit_knee``
    unfold ``unfold_target``                        θ1 < ``unfold_exit_hip``
    balance ``G @ (θ0, θ̇0, θm)`` with ``balance_kp``  never
    ====== ======================================== =====================================

    ``G`` is ``balance_gains``, a 2 × 3 matrix (rows hip, knee): when the robot stands on its
    toe (θ0 > 0) a positive hip gain folds the trunk forward, which rotates the legs back until
    the heel lands. Gains as in :class:`PhasePD` (kp in 1/rad, kd in s/rad on the normalised
    action). Use :meth:`policy` for a fresh closed-loop policy (it carries the phase).
    """

    wind_time: float
    wind_target: tuple[float, float]
    fold_min_time: float
    fold_exit_pitch: float
    extend_target: tuple[float, float]
    extend_exit_knee: float
    unfold_target: tuple[float, float]
    unfold_exit_hip: float
    kp: float
    kd: float
    balance_gains: tuple[tuple[float, float, float], tuple[float, float, float]]
    balance_kp: float

    def __post_init__(self) -> None:
        if not (self.wind_time >= 0 and self.fold_min_time >= 0):
            raise ConfigError(
                f"TriggeredPD wind_time and fold_min_time must be >= 0 s, got "
                f"{self.wind_time!r} and {self.fold_min_time!r}"
            )
        if np.shape(self.balance_gains) != (2, 3):
            raise ConfigError("TriggeredPD balance_gains must be 2 x 3 (hip, knee) x (θ0, θ̇0, θm)")

    def next_phase(self, phase: int, since: float, obs: np.ndarray, t: float) -> tuple[int, float]:
        """(phase, its start time) after observing ``obs`` at time ``t`` (s) in ``phase`` (an
        index), which began at time ``since``."""
        if phase == 0 and t >= self.wind_time - 1e-9:
            phase, since = 1, t
        if (
            phase == 1
            and t >= since + self.fold_min_time - 1e-9
            and obs[3] > 0
            and obs[0] > self.fold_exit_pitch
        ):
            phase, since = 2, t
        if phase == 2 and obs[2] < self.extend_exit_knee:
            phase, since = 3, t
        if phase == 3 and obs[1] < self.unfold_exit_hip:
            phase, since = 4, t
        return phase, since

    def action(self, phase: int, obs: np.ndarray, theta_m: float) -> np.ndarray:
        """The normalised torques (hip, knee) in ``phase`` for ``obs`` and θm (``info``)."""
        if phase == 1:
            return np.ones(2)
        kp = self.kp
        if phase == 0:
            target = np.array(self.wind_target)
        elif phase == 2:
            target = np.array(self.extend_target)
        elif phase == 3:
            target = np.array(self.unfold_target)
        else:
            target = np.array(self.balance_gains) @ np.array([obs[0], obs[3], theta_m])
            kp = self.balance_kp
        return np.clip(kp * (target - obs[1:3]) - self.kd * obs[4:6], -1.0, 1.0)

    def policy(self) -> TriggeredPolicy:
        """A fresh closed-loop policy starting in the first phase."""
        return TriggeredPolicy(self)

    def save(self, path: Path) -> None:
        """Write the controller as JSON."""
        write_json(Path(path), asdict(self))

    @classmethod
    def load(cls, path: Path) -> TriggeredPD:
        """Read a controller written by :meth:`save` (keys other than the fields are ignored:
        a fixture may document itself)."""
        raw = json.loads(path.read_text())
        try:
            kwargs = {f: raw[f] for f in cls.__dataclass_fields__}
        except KeyError as missing:
            raise ConfigError(f"{path}: TriggeredPD field {missing} is missing") from None
        for name in ("wind_target", "extend_target", "unfold_target"):
            kwargs[name] = tuple(kwargs[name])
        kwargs["balance_gains"] = tuple(tuple(row) for row in kwargs["balance_gains"])
        return cls(**kwargs)


@dataclass
class TriggeredPolicy:
    """A :class:`TriggeredPD` with its current phase: call it with each step's obs and info."""

    controller: TriggeredPD
    phase: int = 0
    since: float = 0.0

    def __call__(self, obs: np.ndarray, info: dict) -> np.ndarray:
        self.phase, self.since = self.controller.next_phase(
            self.phase, self.since, obs, info["time"]
        )
        return self.controller.action(self.phase, obs, info["theta_m"])


def quasi_static_margin(env: StandUp, n: int = 60) -> float:
    """Smallest distance (m) by which the COM is behind the heel, over an ``n`` × ``n`` grid of
    knee and hip angles in range, with the shank pitched so that heel and seat both touch the
    floor (bisection on the pitch). Positive: there is no quasi-static way up from the seat.
    Uses ``env``'s model and data (its state is overwritten)."""
    m, d = env.model, env.data
    seat, foot = m.geom("seat").id, m.geom("foot").id
    heel_x = m.geom_pos[foot][0] - m.geom_size[foot][1]  # the foot capsule's back end

    def heel() -> np.ndarray:
        return d.xpos[1] + d.xmat[1].reshape(3, 3) @ np.array([heel_x, 0.0, 0.0])

    worst = -np.inf
    for hip in np.deg2rad(np.linspace(-3, 170, n)):
        for knee in np.deg2rad(np.linspace(-3, 145, n)):
            # bisection on the pitch for which the seat bottom and heel bottom are level
            def gap(pitch: float, knee: float = knee, hip: float = hip) -> float:
                d.qpos[:] = [0, 0, pitch, knee, hip]
                mujoco.mj_kinematics(m, d)
                return (d.geom_xpos[seat][2] - 0.03) - (heel()[2] - 0.012)

            lo, hi = -np.pi / 2, 0.0  # shank leaning back: the heel is the foot's lowest point
            if gap(lo) * gap(hi) > 0:
                continue  # the seat cannot reach the floor with the heel down
            for _ in range(40):
                mid = 0.5 * (lo + hi)
                lo, hi = (mid, hi) if gap(lo) * gap(mid) > 0 else (lo, mid)
            gap(lo)
            mujoco.mj_comPos(m, d)
            worst = max(worst, d.subtree_com[1][0] - heel()[0])
    return -worst
