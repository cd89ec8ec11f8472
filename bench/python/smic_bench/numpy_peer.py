"""Peer 1: model 1's closed loop in NumPy, written the way a researcher would (hand RK4 loop).

The plant terms are the closed form of docs/method.md §2.3/§2.5 (as typed in ``tests/model1_reference.py``);
the SMIC law is docs/method.md §1.10 with the packed gains of :func:`smic.prepare` (the same numbers the
core receives).  Supported: the default variant (SMIC law, ``slow_configuration = measured``,
contact-force compensation on or off, no fast law, square task); anything else raises.
"""

from __future__ import annotations

import numpy as np

from smic import _core

from .reference import reference, road


def unpack(layout: dict, vec) -> dict:
    """``{name: value}`` of a packed vector by its manifest layout (matrices row-major)."""
    out = {}
    for e in layout["entries"]:
        n = int(np.prod(e["shape"])) if e["shape"] else 1
        v = np.asarray(vec[e["offset"]:e["offset"] + n], dtype=float)
        out[e["name"]] = v.reshape(e["shape"]) if e["shape"] else float(v[0])
    return out


class Model1Terms:
    """Closed-form model-1 terms for one parameter set (docs/method.md §2.3, §2.5)."""

    def __init__(self, P: dict):
        self.P = P
        self.l1, self.l2 = P["L1"] / 2, P["L2"] / 2
        self.m_t = P["m_b"] + P["m1"] + P["m2"]
        self.a1 = P["m1"] * self.l1 + P["m2"] * P["L1"]
        self.b2 = P["m2"] * P["L1"] * self.l2

    def trig(self, q):
        th1, th2 = q[2], q[3]
        return (np.sin(th1), np.cos(th1), np.sin(th1 + th2), np.cos(th1 + th2), np.sin(th2),
                np.cos(th2))

    def mass_matrix(self, q):
        P, l1, l2, a1 = self.P, self.l1, self.l2, self.a1
        s1, c1, s12, c12, s2, c2 = self.trig(q)
        m2, L1 = P["m2"], P["L1"]
        Myt1 = a1 * c1 + m2 * l2 * c12
        Myt2 = m2 * l2 * c12
        Mxt1 = -a1 * s1 - m2 * l2 * s12
        Mxt2 = -m2 * l2 * s12
        M11 = P["I1"] + P["I2"] + P["m1"] * l1**2 + m2 * (L1**2 + l2**2 + 2 * L1 * l2 * c2)
        M12 = P["I2"] + m2 * (l2**2 + L1 * l2 * c2)
        M22 = P["I2"] + m2 * l2**2
        return np.array([[self.m_t, 0.0, Myt1, Myt2],
                         [0.0, P["m_v"] + self.m_t, Mxt1, Mxt2],
                         [Myt1, Mxt1, M11, M12],
                         [Myt2, Mxt2, M12, M22]])

    def bias(self, q, qd):
        """C(q, qd) qd + G(q) (no spring, damper or contact)."""
        P, l2, a1, b2 = self.P, self.l2, self.a1, self.b2
        s1, c1, s12, c12, s2, c2 = self.trig(q)
        t1, t2 = qd[2], qd[3]
        w12 = t1 + t2
        m2, g = P["m2"], P["g"]
        Cqd = np.array([-a1 * s1 * t1**2 - m2 * l2 * s12 * w12**2,
                        -a1 * c1 * t1**2 - m2 * l2 * c12 * w12**2,
                        -b2 * s2 * t2 * (2 * t1 + t2),
                        b2 * s2 * t1**2])
        G = np.array([self.m_t * g, 0.0, g * (a1 * c1 + m2 * l2 * c12), g * m2 * l2 * c12])
        return Cqd + G

    def end_effector(self, q):
        s1, c1, s12, c12, _, _ = self.trig(q)
        L1, L2 = self.P["L1"], self.P["L2"]
        return np.array([q[1] + L1 * c1 + L2 * c12, q[0] + L1 * s1 + L2 * s12])

    def contact_jacobian(self, q):
        s1, c1, s12, c12, _, _ = self.trig(q)
        L1, L2 = self.P["L1"], self.P["L2"]
        return np.array([[0.0, 1.0, -L1 * s1 - L2 * s12, -L2 * s12],
                         [1.0, 0.0, L1 * c1 + L2 * c12, L2 * c12]])

    def task(self, q):
        pe = self.end_effector(q)
        return np.array([pe[0], pe[1], q[1]])

    def task_jacobian(self, q):
        """J = d[x_e, y_e, x_b] / d[x, theta1, theta2]."""
        s1, c1, s12, c12, _, _ = self.trig(q)
        L1, L2 = self.P["L1"], self.P["L2"]
        return np.array([[1.0, -L1 * s1 - L2 * s12, -L2 * s12],
                         [0.0, L1 * c1 + L2 * c12, L2 * c12],
                         [1.0, 0.0, 0.0]])

    def task_jdqd(self, q, qd):
        s1, c1, s12, c12, _, _ = self.trig(q)
        L1, L2 = self.P["L1"], self.P["L2"]
        t1, w12 = qd[2], qd[2] + qd[3]
        return np.array([-L1 * c1 * t1**2 - L2 * c12 * w12**2,
                         -L1 * s1 * t1**2 - L2 * s12 * w12**2, 0.0])


class NumpyClosedLoop:
    """Model-1 SMIC closed loop (contact, slow law (22)-(25'), compensator (15), plant (1')).

    Parameters
    ----------
    run : smic.simulate.RunInputs
        From :func:`smic.prepare` (parameters, packed gains, environment, references, x0).
    model : smic.Model
        For the parameter and controller layouts.
    """

    #: the plant variant :meth:`plant_acceleration` implements (a subclass may bring another)
    PLANT = _core.PlantVariant.FLEXIBLE

    def __init__(self, run, model):
        if model.name != "model1":
            raise ValueError(f"the NumPy peer implements model1 only, not {model.name}")
        names = [e["name"] for e in model.layouts["p"]["entries"]]
        self.plant = Model1Terms(dict(zip(names, run.p)))
        self.ctl_model = Model1Terms(dict(zip(names, run.pm)))
        self.C = unpack(model.layouts["pc"], run.pc)
        self.E = unpack(model.layouts["pe"], run.pe)
        C = self.C
        unsupported = {"w_impedance": C["w_impedance"] != 0, "w_quasi_static": C["w_quasi_static"] != 0,
                       "w_rigid": C["w_rigid"] != 0, "Kp_eta": np.any(C["Kp_eta"] != 0),
                       "Kp_ydot": np.any(C["Kp_ydot"] != 0), "w_secondary": np.any(C["w_secondary"] != 0)}
        bad = [k for k, v in unsupported.items() if v]
        if (bad or run.plant != self.PLANT
                or run.control != _core.ControlMode.CONTINUOUS):
            raise ValueError(f"NumPy peer: unsupported controller/plant variant ({bad}, plant "
                             f"{run.plant}, control {run.control}); it implements the default law")
        self.run = run
        self.force_map = np.array(model.manifest["task"]["force_map"], dtype=float)
        self.ny, self.nq, self.m = model.ny, model.nq, model.m
        C = self.C
        # constant products of the law (23), formed once like any hand-written controller would
        self.F2A = C["F2"] @ C["A"]
        self.F2K1 = C["F2"] @ C["K1"]
        self.F1F2K2 = C["F1"] + C["F2"] @ C["K2"]
        self.F2K3 = C["F2"] @ C["K3"]

    def rhs(self, t, x):
        """Closed-loop state derivative at time ``t`` [s], state ``x`` (14,) -> (14,)."""
        nq, m, C, E = self.nq, self.m, self.C, self.E
        q, qd = x[:nq], x[nq:2 * nq]
        Zc, Is = x[2 * nq:2 * nq + m], x[2 * nq + m:]
        ref = reference(self.run, t)
        xd, vd, ad, Fd = ref[:m], ref[m:2 * m], ref[2 * m:3 * m], ref[3 * m:]
        ur = road(self.run, t, 1)
        # contact: unilateral compliant plane, frictionless
        pl, ct = self.plant, self.ctl_model
        n = E["normal"]
        pe = pl.end_effector(q)
        Jc = pl.contact_jacobian(q)
        delta = n @ (pe - E["position"])
        delta_d = n @ (Jc @ qd)
        Fn = max(0.0, E["K_w"] * delta + E["c_w"] * delta_d) if delta > 0 else 0.0
        f_env = Fn * n
        Qc = -Jc.T @ f_env
        F = self.force_map @ f_env
        # SMIC slow law at q_k = q (measured y), with the controller's model
        Th_d = qd[1:]
        J = ct.task_jacobian(q)
        e = ct.task(q) - xd
        ed = J @ Th_d - vd
        ef = F - Fd
        s = ed + C["F1"] @ e + C["F2"] @ Zc
        Fs = C["k_s"] * np.clip(s / C["phi"], -1.0, 1.0) + C["beta"] * Is
        Ls = self.F2A @ Zc + self.F2K1 @ e + self.F1F2K2 @ ed + self.F2K3 @ ef - ad + Fs
        qdk = np.concatenate([ur[1:2], Th_d])  # y_dot = u_r_dot in the slow model
        jd = ct.task_jdqd(q, qdk)
        Jsharp = J.T @ np.linalg.inv(J @ J.T + C["k_m"] * np.eye(m))
        Thdd = -Jsharp @ (Ls + jd)
        Mk = ct.mass_matrix(q)
        bias = ct.bias(q, qdk)[1:] + Mk[1:, 0] * ur[2]
        tau = Mk[1:, 1:] @ Thdd + bias + C["w_comp"] * (J.T @ F)
        qdd = self.plant_acceleration(q, qd, tau, Qc, ur)
        Zc_dot = C["A"] @ Zc + C["K1"] @ e + C["K2"] @ ed + C["K3"] @ ef
        return np.concatenate([qd, qdd, Zc_dot, s])

    def plant_acceleration(self, q, qd, tau, Qc, ur):
        """q'' (4,) of the plant (1') under the inputs ``tau`` (3,) and the contact force ``Qc`` (4,).

        ``ur`` is ``[u_r, u_r', u_r'']`` (3,).  M q'' = [-k (y - u_r) - c (y' - u_r'); tau] + Q_c
        - C q' - G, with the closed form of the plant parameters.
        """
        pl = self.plant
        P = pl.P
        f = np.concatenate([[-P["k"] * (q[0] - ur[0]) - P["c"] * (qd[0] - ur[1])], tau])
        return np.linalg.solve(pl.mass_matrix(q), f + Qc - pl.bias(q, qd))

    def initial_state(self):
        """x(0) with Z_c(0) = -F2^-1 (e_dot(0) + F1 e(0)) and I_s(0) = 0 (docs/method.md §1.10)."""
        nq, m, C = self.nq, self.m, self.C
        x0 = np.asarray(self.run.x0, dtype=float)
        q, qd = x0[:nq], x0[nq:]
        ref = reference(self.run, 0.0)
        ct = self.ctl_model
        e = ct.task(q) - ref[:m]
        ed = ct.task_jacobian(q) @ qd[1:] - ref[m:2 * m]
        zc = -np.linalg.solve(C["F2"], ed + C["F1"] @ e)
        return np.concatenate([x0, zc, np.zeros(m)])

    def simulate(self, nsteps: int, x=None, k0: int = 0):
        """Classical RK4 at the run's dt for ``nsteps`` steps; returns the final state (14,).

        ``x`` is the state at step ``k0`` (time ``k0 dt``; default: :meth:`initial_state` at 0),
        so that a trajectory can be sampled by consecutive calls.
        """
        h = self.run.dt
        x = self.initial_state() if x is None else np.array(x, dtype=float)
        f = self.rhs
        for k in range(k0, k0 + nsteps):
            t = k * h
            k1 = f(t, x)
            k2 = f(t + 0.5 * h, x + 0.5 * h * k1)
            k3 = f(t + 0.5 * h, x + 0.5 * h * k2)
            k4 = f(t + h, x + h * k3)
            x = x + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x
