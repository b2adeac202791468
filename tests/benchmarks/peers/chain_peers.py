"""The planar chain of specs/families/chain.yaml on the peers: Pinocchio's ABA integrated by
scipy's DOP853 in minimal coordinates (joint angles), and MuJoCo's RK4 at a fixed step.

Run in the bench's own environment, never cdyn's (pin, mujoco and scipy are no cdyn
dependencies):

    /work/benchvenv/bin/python tests/benchmarks/peers/chain_peers.py pinocchio N T_END RTOL
    /work/benchvenv/bin/python tests/benchmarks/peers/chain_peers.py mujoco N T_END DT

The system is the spec's: N unit point masses on massless links of length L = 1, joint 0
pinned at the origin, gravity g = 9.81 along -y, released at rest on a straight line 30
degrees below the horizontal (so theta_1 = -pi/6 and the relative angles are zero). Prints
one JSON line: the integration wall time, the right-hand side count, and the Cartesian
positions [x_1, y_1, ..., x_N, y_N] at T_END (computed from the angles, as cdyn's
coordinates), for the bench to compare against a tight reference.
"""

from __future__ import annotations

import json
import sys
import time

import numpy as np

G, L, MASS = 9.81, 1.0, 1.0
THETA_START = -np.pi / 6


def positions(theta: np.ndarray) -> np.ndarray:
    """[x_1, y_1, ..., x_N, y_N] (2N) of the masses from the relative joint angles (N)."""
    absolute = np.cumsum(theta)
    x, y = np.cumsum(L * np.cos(absolute)), np.cumsum(L * np.sin(absolute))
    return np.column_stack([x, y]).ravel()


def pinocchio_run(N: int, t_end: float, rtol: float) -> dict:
    import pinocchio as pin
    from scipy.integrate import solve_ivp

    model = pin.Model()
    model.gravity.linear = np.array([0.0, -G, 0.0])
    parent = 0
    for k in range(N):
        placement = pin.SE3(np.eye(3), np.array([L if k else 0.0, 0.0, 0.0]))
        parent = model.addJoint(parent, pin.JointModelRZ(), placement, f"j{k}")
        # a point mass at the link's end: mass, its lever, zero rotational inertia
        model.appendBodyToJoint(parent, pin.Inertia(MASS, np.array([L, 0.0, 0.0]),
                                                    np.zeros((3, 3))), pin.SE3.Identity())
    data = model.createData()
    tau = np.zeros(N)
    count = [0]

    def f(_t, y):
        count[0] += 1
        return np.concatenate([y[N:], pin.aba(model, data, y[:N], y[N:], tau)])

    y0 = np.zeros(2 * N)
    y0[0] = THETA_START
    started = time.perf_counter()
    sol = solve_ivp(f, (0.0, t_end), y0, method="DOP853", rtol=rtol, atol=rtol * 1e-2)
    wall = time.perf_counter() - started
    return {"integrate_s": wall, "nfev": count[0], "steps": int(sol.t.size - 1),
            "q": positions(sol.y[:N, -1]).tolist(), "ok": bool(sol.success)}


def mujoco_xml(N: int, dt: float) -> str:
    body = ""
    for k in reversed(range(N)):
        pos = f"{L if k else 0.0} 0 0"
        body = (f'<body pos="{pos}"><joint type="hinge" axis="0 0 1"/>'
                f'<inertial pos="{L} 0 0" mass="{MASS}" diaginertia="1e-12 1e-12 1e-12"/>'
                f"{body}</body>")
    return (f'<mujoco><option timestep="{dt}" integrator="RK4" gravity="0 {-G} 0"/>'
            f"<worldbody>{body}</worldbody></mujoco>")


def mujoco_run(N: int, t_end: float, dt: float) -> dict:
    import mujoco

    sys.setrecursionlimit(max(10000, 10 * N))
    model = mujoco.MjModel.from_xml_string(mujoco_xml(N, dt))
    data = mujoco.MjData(model)
    data.qpos[0] = THETA_START
    steps = int(round(t_end / dt))
    started = time.perf_counter()
    for _ in range(steps):
        mujoco.mj_step(model, data)
    wall = time.perf_counter() - started
    return {"integrate_s": wall, "nfev": 4 * steps, "steps": steps,
            "q": positions(np.array(data.qpos)).tolist(), "ok": True}


def main(argv: list[str]) -> int:
    peer, N, t_end, setting = argv[0], int(argv[1]), float(argv[2]), float(argv[3])
    run = pinocchio_run if peer == "pinocchio" else mujoco_run
    print(json.dumps(run(N, t_end, setting)))
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
