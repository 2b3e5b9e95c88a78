"""What a run does about a robot file's collision geometry and joint limits: a Simulator monitor.

``robot.self_collision`` says what the file's collision geometry does in the plant:

* ``ignore``: every collision geometry is filtered out of contact (a SceneGraph collision
  filter excluding them all from each other), so the links pass through one another; the run
  says how many geometries it filtered (``RunGuard.summary``).
* ``stop`` (the default): the monitor ends the run, with :class:`SelfCollisionError` naming the
  two bodies, the time and the configuration, when the signed distance of a pair (SceneGraph
  ``ComputeSignedDistancePairwiseClosestPoints``, pairs Drake does not filter: not bodies
  joined by a joint) falls below ``robot.collision_margin`` (m). Until then no contact force
  acts (the loop's contexts carry a transient filter of every pair; the monitor queries a second
  context of the plant without it), so a stop is never preceded by stiff overlap forces.
* ``simulate``: Drake's contact model on the continuous plant (hydroelastic where the file gives
  hydroelastic properties, point contact otherwise) acts between the links; contact forces are
  internal, so the total momentum the controller's model assumes is kept.

``robot.joint_limits`` says what the file's position limits (``model.joint_limits``) do:
``refuse`` (the default) ends the run with :class:`JointLimitError` naming the joint, the limit,
the time and the configuration as soon as a joint is beyond a limit; ``report`` lets it run and
records the worst excursion per joint (in the run's metrics); ``ignore`` checks nothing.

The monitor (``Simulator.set_monitor``) reads the plant's state after every step and returns
``EventStatus.ReachedTermination`` to stop; ``run_loop`` then raises the recorded error, so the
Simulator is left in a consistent state at the step where the event was seen (no exception out
of a calc method). The thesis's arm has no collision geometry and no limits: no guard.
"""

from __future__ import annotations

import numpy as np
from pydrake.geometry import CollisionFilterDeclaration, GeometrySet, Role
from pydrake.systems.framework import EventStatus

from ffsms_drake.common.yaml_config import ConfigError
from ffsms_drake.diagrams.robot_spec import JOINT_LIMIT_MODES, SELF_COLLISION_MODES
from ffsms_drake.model.joint_limits import LIMIT_SLACK, joint_limits


class SelfCollisionError(RuntimeError):
    """Two bodies of the robot came closer than the margin (``self_collision: stop``)."""


class JointLimitError(RuntimeError):
    """A joint went beyond a limit of its file (``joint_limits: refuse``)."""


def filter_all_collisions(free_floating_plant, transient: bool = False):
    """Exclude every collision geometry of the plant from contact with every other (in the
    SceneGraph's model, before any Context is made). Returns how many there are and, with
    ``transient``, the filter's id (a context can remove it again: ``RemoveDeclaration``)."""
    sg = free_floating_plant.scene_graph
    ids = sg.model_inspector().GetAllGeometryIds(Role.kProximity)
    declaration = CollisionFilterDeclaration().ExcludeWithin(GeometrySet(ids))
    manager = sg.collision_filter_manager()
    if transient:
        return len(ids), manager.ApplyTransient(declaration)
    if ids:
        manager.Apply(declaration)
    return len(ids)


def closest_pair(plant, plant_context, margin: float):
    """(body A, body B, signed distance m) of the closest pair of bodies closer than ``margin``
    (SceneGraph ``ComputeSignedDistancePairwiseClosestPoints``, the pairs Drake does not filter),
    or None. ``plant_context``: the plant's in a diagram that connects it to its SceneGraph."""
    query = plant.get_geometry_query_input_port().Eval(plant_context)
    pairs = [p for p in query.ComputeSignedDistancePairwiseClosestPoints(max_distance=margin) if p.distance < margin]
    if not pairs:
        return None
    p = min(pairs, key=lambda p: p.distance)
    inspector = query.inspector()
    a, b = (plant.GetBodyFromFrameId(inspector.GetFrameId(g)).name() for g in (p.id_A, p.id_B))
    return a, b, float(p.distance)


class RunGuard:
    """The monitor of one file robot's loop: self-collision and joint limits (module docstring).

    Args:
        free_floating_plant: the loop's FreeFloatingPlant (its MultibodyPlant and SceneGraph).
        self_collision, collision_margin: the mode and the margin, m.
        limits_mode: ``robot.joint_limits``.

    Call :meth:`reset` before a run (a sweep reuses one diagram), use the instance as the
    Simulator's monitor, then :meth:`raise_if_stopped` and :meth:`summary`.
    """

    def __init__(self, free_floating_plant, self_collision: str, collision_margin: float, limits_mode: str):
        model = free_floating_plant.model
        # the reduced-dynamics plant (plant: analytic) has no SceneGraph and no contact: its joint
        # positions come from its multibody_state port, laid out as its model's MultibodyPlant's
        self._reduced = not hasattr(free_floating_plant, "scene_graph")
        self._fp = free_floating_plant
        self._plant = model.plant if self._reduced else free_floating_plant.plant
        self.collision_mode, self.margin, self.limits_mode = self_collision, float(collision_margin), limits_mode
        self.limits = joint_limits(model)
        self._q_index = np.array([self._plant.GetJointByName(n).position_start() for n in model.joint_names])
        self.n_geometries = self._plant.num_collision_geometries()
        if self._reduced and self_collision != "ignore" and self.n_geometries > 1:
            raise ConfigError(f"robot.self_collision: {self_collision} needs the MultibodyPlant and its SceneGraph "
                              f"(the file has {self.n_geometries} collision geometries); the reduced-dynamics "
                              "plant (plant: analytic) has no contact: set self_collision: ignore, or plant: multibody")
        self.filtered = filter_all_collisions(free_floating_plant) if self_collision == "ignore" and not self._reduced else 0
        self._watch_collisions = self_collision == "stop" and self.n_geometries > 1
        self._watch_limits = limits_mode != "ignore" and self.limits.any
        self._probe = None
        if self._watch_collisions:
            # the loop's plant feels no contact (a stop must not be preceded by the stiff contact
            # forces of the overlap, which a fixed step can turn into NaN); a second context of the
            # same diagram, without that filter, answers the distance queries at the loop's positions
            _, filter_id = filter_all_collisions(free_floating_plant, transient=True)
            probe = free_floating_plant.CreateDefaultContext()
            sg = free_floating_plant.scene_graph
            sg.collision_filter_manager(sg.GetMyMutableContextFromRoot(probe)).RemoveDeclaration(filter_id)
            self._probe = (probe, self._plant.GetMyMutableContextFromRoot(probe))
        self.reset()

    @property
    def active(self) -> bool:
        """Whether the monitor has anything to check (else the loop need not install it)."""
        return self._watch_collisions or self._watch_limits

    def reset(self) -> None:
        """Forget the previous run's stop and worst excursions."""
        self.stopped = None
        n = len(self.limits.names)
        self._worst = np.zeros(n)
        self._worst_t = np.zeros(n)

    def _positions(self, root_context) -> np.ndarray:
        """The plant's generalized positions (its MultibodyPlant's layout) at ``root_context``."""
        if self._reduced:
            x = self._fp.GetOutputPort("multibody_state").Eval(self._fp.GetMyContextFromRoot(root_context))
            return x[:self._plant.num_positions()]
        return self._plant.GetPositions(self._plant.GetMyContextFromRoot(root_context))

    def __call__(self, root_context):
        t = root_context.get_time()
        positions = self._positions(root_context)
        q = positions[self._q_index]
        if self._watch_limits:
            status = self._check_limits(t, q)
            if status is not None:
                return status
        if self._watch_collisions:
            probe = self._probe[1]
            self._plant.SetPositions(probe, positions)
            close = closest_pair(self._plant, probe, self.margin)
            if close is not None:
                a, b, distance = close
                self.stopped = SelfCollisionError(
                    f"self-collision: bodies '{a}' and '{b}' at signed distance {distance:.6g} m < margin "
                    f"{self.margin:g} m at t = {t:.6f} s, q = {self._configuration(q)} "
                    "(robot.self_collision: stop; ignore or simulate to run through)")
                return EventStatus.ReachedTermination(self._fp, str(self.stopped))
        return EventStatus.Succeeded()

    def path_collision(self, trajectory, t_end: float, step: float = 1.0 / 256.0):
        """Where a joint path q(t) (``trajectory.evaluate(t)[0]``, rad, m) first brings two bodies
        closer than the margin, sampled every ``step`` s on [0, t_end]: a message naming them,
        the time and the configuration, or None. Self-collision depends on q alone (the base's
        pose moves every body together), so a perfectly tracked path is checked without a run."""
        if not self._watch_collisions:
            return None
        model, pc = self._fp.model, self._probe[1]
        for t in np.append(np.arange(0.0, t_end, step), t_end):
            q = np.asarray(trajectory.evaluate(float(t))[0], float)
            model.centered_positions(q, None, context=pc)
            close = closest_pair(self._plant, pc, self.margin)
            if close is not None:
                a, b, distance = close
                return (f"the planned path brings bodies '{a}' and '{b}' to signed distance {distance:.6g} m < "
                        f"margin {self.margin:g} m at t = {t:.6f} s, q = {self._configuration(q)} "
                        "(robot.self_collision: stop; ignore or simulate to run it anyway)")
        return None

    def after(self, other):
        """This monitor, run after ``other`` (another monitor, or None: this one alone); the first
        that does not succeed ends the step's check."""
        if other is None:
            return self

        def both(root_context):
            status = other(root_context)
            return status if status.severity() != EventStatus.Severity.kSucceeded else self(root_context)

        return both

    def _check_limits(self, t, q):
        exc = self.limits.excursion(q)
        worse = np.abs(exc) > np.abs(self._worst)
        self._worst[worse], self._worst_t[worse] = exc[worse], t
        out = np.flatnonzero(np.abs(exc) > LIMIT_SLACK)
        if self.limits_mode != "refuse" or out.size == 0:
            return None
        i = int(out[0])
        self.stopped = JointLimitError(
            f"joint limit: joint '{self.limits.names[i]}' at {self.limits.describe(i, q[i])} is beyond its "
            f"{self.limits.limit_text(i, np.sign(exc[i]))} at t = {t:.6f} s, q = {self._configuration(q)} "
            "(robot.joint_limits: refuse; report to run through)")
        return EventStatus.ReachedTermination(self._fp, str(self.stopped))

    def _configuration(self, q) -> str:
        return "[" + ", ".join(self.limits.describe(i, x) for i, x in enumerate(q)) + "]"

    def check_start(self, root_context) -> None:
        """Check the state a run starts from (the Simulator's monitor sees the state after each
        step only), raising the error of a start already in collision or beyond a limit."""
        if self.active:
            self(root_context)
            self.raise_if_stopped()

    def raise_if_stopped(self) -> None:
        """Raise the error that stopped the last run, if any."""
        if self.stopped is not None:
            raise self.stopped

    def summary(self) -> dict:
        """What the run did about contact and limits: the modes, the collision geometries (and
        how many were filtered), the finite limits (deg, m) and, for each joint that went beyond
        one, its worst excursion (file units) and when."""
        out = {"self_collision": self.collision_mode, "collision_geometries": int(self.n_geometries),
               "joint_limits": self.limits_mode, "limits": self.limits.finite()}
        if self.collision_mode == "stop":
            out["collision_margin_m"] = self.margin
        if self.filtered:
            out["filtered_collision_geometries"] = int(self.filtered)
        if self.limits_mode != "ignore":
            out["worst_excursion"] = {
                self.limits.names[i]: {"beyond": self.limits.in_file_units(i, abs(self._worst[i])),
                                       "unit": "m" if self.limits.prismatic[i] else "deg",
                                       "side": "upper" if self._worst[i] > 0 else "lower",
                                       "t_s": float(self._worst_t[i])}
                for i in np.flatnonzero(np.abs(self._worst) > LIMIT_SLACK)}
        return out


def make_guard(cfg, free_floating_plant) -> RunGuard:
    """The guard of a file robot's loop from ``cfg.robot`` (applies ``ignore``'s filter at once)."""
    r = cfg.robot
    return RunGuard(free_floating_plant, r.self_collision, r.collision_margin, r.joint_limits)


__all__ = ["JOINT_LIMIT_MODES", "JointLimitError", "RunGuard", "SELF_COLLISION_MODES", "SelfCollisionError",
           "filter_all_collisions", "make_guard"]
