"""Shared test helpers."""

from ffsms_drake.model.parameters import FFSMSParameters


def random_parameters(rng, spread=0.3):
    """A random but physical parameter set around the nominal one."""
    p = FFSMSParameters.nominal()
    return FFSMSParameters(
        m=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.m),
        I=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.I),
        l=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.l),
        r=tuple(x * rng.uniform(1 - spread, 1 + spread) for x in p.r),
    )


def thesis_multibody(params):
    """The thesis arm on MultibodyPlant (``FreeFloatingModel`` on ``ffsms_urdf``, planar): the
    independent reference for the closed forms (as Drake's acrobot multibody_dynamics_test)."""
    from ffsms_drake.model.free_floating import FreeFloatingModel
    from ffsms_drake.model.urdf import ffsms_urdf

    return FreeFloatingModel.from_string(ffsms_urdf(params), end_effector=("end_effector", [0.0, 0.0, 0.0]),
                                         mode="planar")


def multibody_forward_dynamics(mbp, q, qdot, tau, h_cm=0.0):
    """q'' = H*^-1 (tau - b*) of the MultibodyPlant model, rad/s^2."""
    import numpy as np

    H, b = mbp.arm_dynamics(q, qdot, h_cm)
    return np.linalg.solve(H, np.asarray(tau, float) - b)


def multibody_measured(mbp, theta0, q, qdot, h_cm=0.0):
    """The 14 measured signals of Section 4.4 from the MultibodyPlant model: the pose from the CM,
    theta0' from the base velocity, and the end-effector rates J q' plus the rigid turn about the
    CM that h_CM adds at fixed q (theta0'(q' = 0) [-y_E, x_E, 1])."""
    import numpy as np

    pose = mbp.end_effector_pose(q, theta0)
    spin = mbp.base_velocity(q, np.zeros(3), h_cm, theta0)[2]
    rates = mbp.J_star(q, theta0) @ np.asarray(qdot, float) + spin * np.array([-pose[1], pose[0], 1.0])
    th0d = mbp.base_velocity(q, qdot, h_cm, theta0)[2]
    return np.concatenate([q, qdot, [theta0, th0d], pose, rates])


def fix_stop_inputs(system, context, sigma: float = 0.0) -> None:
    """Fix a Cartesian law's singularity-stop inputs, if it has them: sigma_0 (default 0, "not
    known": the law takes |measure|) and the integrated shortfall (nothing integrated yet)."""
    import numpy as np

    for name, value in (("sigma_0", sigma), ("shortfall", 0.0)):
        if system.HasInputPort(name):
            port = system.GetInputPort(name)
            port.FixValue(context, np.full(port.size(), value))


def doc_tool(name: str):
    """The generator script ``docs/<name>.py`` loaded as a module (docs/ is no package)."""
    import importlib.util
    from pathlib import Path

    path = Path(__file__).resolve().parents[1] / "docs" / f"{name}.py"
    spec = importlib.util.spec_from_file_location(name, path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod
