"""An independent numpy model of the LWR4 from model/lwr4.json (read with json, not the C++
reader): forward kinematics by the DH chain of docs/model.md, T_i = Rz(q_i + theta_i)
Tz(d_i) Tx(a_i) Rx(alpha_i), and M(q), g(q) as sums over the links of their centre-of-mass
Jacobians, M = sum_i m_i Jv_i^T Jv_i + Jw_i^T R_i I_i R_i^T Jw_i, g = -sum_i m_i Jv_i^T gravity
(none of the generator's CRBA or RNEA)."""
import json
import math
import re

import numpy as np


def _angle(v):
    if isinstance(v, (int, float)):
        return float(v)
    m = re.fullmatch(r"\s*(-?)(\d*\.?\d*)\*?(pi)?(?:/(\d+))?\s*", v)
    if not m:
        raise ValueError(v)
    sign = -1.0 if m.group(1) else 1.0
    k = float(m.group(2)) if m.group(2) else 1.0
    val = k * (math.pi if m.group(3) else 1.0)
    if not m.group(3) and not m.group(2):
        raise ValueError(v)
    if m.group(4):
        val /= float(m.group(4))
    return sign * val


class NumpyModel:
    def __init__(self, path):
        with open(path) as f:
            d = json.load(f)
        self.dh = [(r["a"], _angle(r["alpha"]), r["d"], _angle(r.get("theta_offset", 0.0))) for r in d["dh"]]
        self.mass = [l["mass"] for l in d["links"]]
        self.com = [np.array(l["com"], dtype=float) for l in d["links"]]
        self.inertia = []
        for l in d["links"]:
            I = l["inertia_about_com"]
            self.inertia.append(np.array([[I["xx"], I["xy"], I["xz"]], [I["xy"], I["yy"], I["yz"]],
                                          [I["xz"], I["yz"], I["zz"]]]))
        self.tool = np.array(d["tool_tip_in_flange"], dtype=float)
        self.gravity = np.array(d["gravity"], dtype=float)

    def frames(self, q):
        """Homogeneous transforms of DH frames 1..7 and the tool tip, (8, 4, 4)."""
        T = np.eye(4)
        out = []
        for (a, alpha, d, theta), qi in zip(self.dh, q):
            ct, st = math.cos(qi + theta), math.sin(qi + theta)
            ca, sa = math.cos(alpha), math.sin(alpha)
            A = np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st], [0, sa, ca, d],
                          [0, 0, 0, 1]])
            T = T @ A
            out.append(T.copy())
        tool = T.copy()
        tool[:3, 3] = T[:3, 3] + T[:3, :3] @ self.tool
        out.append(tool)
        return np.array(out)

    def _com_jacobians(self, q):
        F = self.frames(q)
        z = [np.array([0.0, 0.0, 1.0])] + [F[i][:3, 2] for i in range(7)]
        o = [np.zeros(3)] + [F[i][:3, 3] for i in range(7)]
        for i in range(7):
            c = F[i][:3, 3] + F[i][:3, :3] @ self.com[i]
            Jv = np.zeros((3, 7))
            Jw = np.zeros((3, 7))
            for j in range(i + 1):
                Jv[:, j] = np.cross(z[j], c - o[j])
                Jw[:, j] = z[j]
            yield i, F[i][:3, :3], Jv, Jw

    def mass_matrix(self, q):
        M = np.zeros((7, 7))
        for i, R, Jv, Jw in self._com_jacobians(q):
            M += self.mass[i] * Jv.T @ Jv + Jw.T @ (R @ self.inertia[i] @ R.T) @ Jw
        return M

    def gravity_torque(self, q):
        g = np.zeros(7)
        for i, _, Jv, _ in self._com_jacobians(q):
            g -= self.mass[i] * Jv.T @ self.gravity
        return g

    def tool_jacobian(self, q):
        F = self.frames(q)
        p = F[7][:3, 3]
        J = np.zeros((6, 7))
        z = [np.array([0.0, 0.0, 1.0])] + [F[i][:3, 2] for i in range(6)]
        o = [np.zeros(3)] + [F[i][:3, 3] for i in range(6)]
        for j in range(7):
            J[:3, j] = np.cross(z[j], p - o[j])
            J[3:, j] = z[j]
        return J

    def rnea(self, q, qd, qdd):
        """Recursive Newton-Euler in the base frame (a textbook formulation, not the
        generator's local-frame one): tau = M qdd + C qd + g."""
        F = self.frames(q)
        z = [np.array([0.0, 0.0, 1.0])] + [F[i][:3, 2] for i in range(7)]
        o = [np.zeros(3)] + [F[i][:3, 3] for i in range(7)]
        w = np.zeros(3)
        wd = np.zeros(3)
        a = -self.gravity  # origin acceleration of frame 0, gravity as a base acceleration
        forces, moments = [], []
        for i in range(7):
            w_new = w + qd[i] * z[i]
            wd = wd + qdd[i] * z[i] + np.cross(w, qd[i] * z[i])
            w = w_new
            r = o[i + 1] - o[i]
            a = a + np.cross(wd, r) + np.cross(w, np.cross(w, r))
            R = F[i][:3, :3]
            c = R @ self.com[i]
            ac = a + np.cross(wd, c) + np.cross(w, np.cross(w, c))
            I = R @ self.inertia[i] @ R.T
            forces.append(self.mass[i] * ac)
            moments.append(I @ wd + np.cross(w, I @ w))
        tau = np.zeros(7)
        f = np.zeros(3)
        n = np.zeros(3)
        for i in range(6, -1, -1):
            c = F[i][:3, :3] @ self.com[i]
            r_next = o[i + 2] - o[i + 1] if i < 6 else np.zeros(3)
            n = moments[i] + n + np.cross(c, forces[i]) + np.cross(r_next, f)
            f = forces[i] + f
            # n is about the origin of frame i+1 (joint i+1 turns about z_i through o_i)
            tau[i] = z[i] @ (n + np.cross(o[i + 1] - o[i], f))
        return tau
