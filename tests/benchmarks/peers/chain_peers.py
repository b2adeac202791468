"""The planar chain of specs/families/chain.yaml on the peers: Pinocchio's ABA integrated by
scipy's DOP853 in minimal coordinates (joint angles), and MuJoCo's RK4 at a fixed step.

Run in the bench's own environment, never cdyn's (pin, mujoco and scipy are no cdyn
dependencies):

    /work/benchvenv/bin/python tests/benchmarks/peers/chain_peers.py pinocchio N T_END RTOL
    /work/benchvenv/bin/python tests/benchmarks/peers/chain_peers.py mujoco N T_END DT [BUDGET_S]
    /work/benchvenv/bin/python tests/benchmarks/peers/chain_peers.py pinocchio-memory N

The system is the spec's: N unit point masses on massless links of length L = 1, joint 0
pinned at the origin, gravity g = 9.81 along -y, released at rest on a straight line 30
degrees below the horizontal (so theta_1 = -pi/6 and the relative angles are zero). Prints
one JSON line: the setup and integration wall times, the right-hand side count, and the
Cartesian positions [x_1, y_1, ..., x_N, y_N] at T_END (computed from the angles, as cdyn's
coordinates), for the bench to compare against a tight reference.

Pinocchio's memory: ``pinocchio.Data(model)`` allocates, whatever the algorithm used later,
the second-order RNEA derivative tensors ``d2tau_dqdq``, ``d2tau_dvdv``, ``d2tau_dqdv`` and
``d2tau_dadq``, each nv x nv x nv doubles, zeroed in the constructor
(pinocchio/src/multibody/data.hxx): 4 * 8 N^3 bytes, 864 MB at N = 300, 32 GB at N = 1000.
That is Pinocchio's own, not this script's; ``model.createData()`` costs twice that at its
peak (the binding returns a copy), so the script builds ``pinocchio.Data(model)``.
``pinocchio-memory`` prints the RSS after each stage to show it.

MuJoCo: the model is built with the mjSpec API (``mujoco.MjSpec``, bodies added one inside
the other, ``spec.compile()``), not from an MJCF string, whose N-deep nesting the XML
parser refused at N = 1000. With BUDGET_S, when the steps to T_END would take longer than
that (estimated from a few first steps), only as many steps as fit are taken: the JSON then
says ``"partial": true`` with the measured time per step and the projected time to T_END,
and its positions are not those at T_END.
"""

from __future__ import annotations

import json
import resource
import sys
import time

import numpy as np

G, L, MASS = 9.81, 1.0, 1.0
THETA_START = -np.pi / 6
#: MuJoCo needs a positive rotational inertia; the spec's masses are points.
POINT_INERTIA = 1e-12
#: The steps MuJoCo takes to estimate its time per step before choosing how many fit.
MUJOCO_PROBE_STEPS = 3


def positions(theta: np.ndarray) -> np.ndarray:
    """[x_1, y_1, ..., x_N, y_N] (2N) of the masses from the relative joint angles (N)."""
    absolute = np.cumsum(theta)
    x, y = np.cumsum(L * np.cos(absolute)), np.cumsum(L * np.sin(absolute))
    return np.column_stack([x, y]).ravel()


def peak_rss_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024


def current_rss_mb() -> float:
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * resource.getpagesize() / 2**20


def pinocchio_model(N: int):
    """The chain as a Pinocchio model: N revolute joints about z, each link's point mass at
    its end (mass, lever L along the link, zero rotational inertia)."""
    import pinocchio as pin

    model = pin.Model()
    model.gravity.linear = np.array([0.0, -G, 0.0])
    parent = 0
    for k in range(N):
        placement = pin.SE3(np.eye(3), np.array([L if k else 0.0, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{k}")
        model.appendBodyToJoint(parent, pin.Inertia(MASS, np.array([L, 0.0, 0.0]),
                                                    np.zeros((3, 3))), pin.SE3.Identity())
    return model


def pinocchio_run(N: int, t_end: float, rtol: float) -> dict:
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    started = time.perf_counter()
    model = pinocchio_model(N)
    data = pin.Data(model)  # not createData(): that returns a copy (twice the peak RSS)
    tau = np.zeros(N)
    setup = time.perf_counter() - started
    count = [0]

    def f(_t, y):
        count[0] += 1
        return np.concatenate([y[N:], pin.aba(model, data, y[:N], y[N:], tau)])

    y0 = np.zeros(2 * N)
    y0[0] = THETA_START
    started = time.perf_counter()
    sol = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    wall = time.perf_counter() - started
    return {"setup_s": setup, "integrate_s": wall, "nfev": count[0],
            "steps": int(sol.t.size - 1), "q": positions(sol.y[:N, -1]).tolist(),
            "ok": bool(sol.success), "atol": rtol * 1e-2}


def pinocchio_memory(N: int) -> dict:
    """The RSS (MB) after each stage: the model, Data, one ABA, a short DOP853 run."""
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    stages = {"imported": current_rss_mb()}
    model = pinocchio_model(N)
    stages["model"] = current_rss_mb()
    data = pin.Data(model)
    stages["data"], stages["data_peak"] = current_rss_mb(), peak_rss_mb()
    tau, q, v = np.zeros(N), np.zeros(N), np.zeros(N)
    pin.aba(model, data, q, v, tau)
    stages["aba"] = current_rss_mb()
    y0 = np.zeros(2 * N)
    y0[0] = THETA_START
    solve_ivp(lambda _t, y: np.concatenate([y[N:], pin.aba(model, data, y[:N], y[N:], tau)]),
              (0.0, 0.05), y0, method="DOP853", rtol=1e-8, atol=1e-10)
    stages["solve_ivp"], stages["peak"] = current_rss_mb(), peak_rss_mb()
    stages["d2tau_tensors_mb"] = 4 * 8 * N**3 / 2**20
    return stages


def mujoco_model(N: int, dt: float):
    """The chain built with mjSpec (no XML: its nesting depth is N)."""
    import mujoco

    spec = mujoco.MjSpec()
    spec.option.timestep = dt
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_RK4
    spec.option.gravity = [0.0, -G, 0.0]
    body = spec.worldbody
    for k in range(N):
        body = body.add_body(pos=[L if k else 0.0, 0.0, 0.0], mass=MASS, ipos=[L, 0.0, 0.0],
                             inertia=[POINT_INERTIA] * 3, explicitinertial=True)
        body.add_joint(type=mujoco.mjtJoint.mjJNT_HINGE, axis=[0.0, 0.0, 1.0])
    return spec.compile()


def mujoco_run(N: int, t_end: float, dt: float, budget_s: float | None = None) -> dict:
    import mujoco

    started = time.perf_counter()
    model = mujoco_model(N, dt)
    data = mujoco.MjData(model)
    data.qpos[0] = THETA_START
    setup = time.perf_counter() - started
    steps = int(round(t_end / dt))
    taken = steps
    started = time.perf_counter()
    if budget_s is not None and steps > MUJOCO_PROBE_STEPS:
        for _ in range(MUJOCO_PROBE_STEPS):
            mujoco.mj_step(model, data)
        per_step = (time.perf_counter() - started) / MUJOCO_PROBE_STEPS
        taken = min(steps, max(MUJOCO_PROBE_STEPS, int(budget_s / per_step)))
        for _ in range(taken - MUJOCO_PROBE_STEPS):
            mujoco.mj_step(model, data)
    else:
        for _ in range(steps):
            mujoco.mj_step(model, data)
    wall = time.perf_counter() - started
    out = {"setup_s": setup, "integrate_s": wall, "nfev": 4 * taken, "steps": taken,
           "q": positions(np.array(data.qpos)).tolist(), "ok": True,
           "partial": taken < steps}
    if taken < steps:
        out.update(per_step_s=wall / taken, projected_integrate_s=wall / taken * steps,
                   steps_to_t_end=steps, t_reached=taken * dt)
    return out


def main(argv: list[str]) -> int:
    peer, N = argv[0], int(argv[1])
    if peer == "pinocchio-memory":
        print(json.dumps(pinocchio_memory(N)))
    elif peer == "pinocchio":
        print(json.dumps(pinocchio_run(N, float(argv[2]), float(argv[3]))))
    else:
        budget = float(argv[4]) if len(argv) > 4 else None
        print(json.dumps(mujoco_run(N, float(argv[2]), float(argv[3]), budget)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
