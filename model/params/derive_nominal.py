#!/usr/bin/python3
"""Derive the nominal LWR4 inertial parameters from simple link geometry.

KUKA's identified parameters are not public. This script documents where every
number in ../lwr4.json comes from: each link is a solid cylinder (mass, radius,
start and end height along the arm in the stretched q = 0 pose, where the arm
points straight up). Centre of mass and inertia tensor are computed in world
coordinates at q = 0 and expressed in the link's standard-DH frame i, which is
what the generator and the Bullet plant read. Masses follow the public LWR4
URDF masses (about 2.35 kg for links 1-4, 1.6, 1.5 kg, and a light flange
carrying the force sensor and tool).

Run:  /usr/bin/python3 model/params/derive_nominal.py > model/lwr4.json
The output is committed; rerun only when the geometry below changes.
"""
import json
import math

import numpy as np

ALPHA = [math.pi / 2, -math.pi / 2, -math.pi / 2, math.pi / 2, math.pi / 2, -math.pi / 2, 0.0]
ALPHA_TEXT = ["pi/2", "-pi/2", "-pi/2", "pi/2", "pi/2", "-pi/2", "0"]
D = [0.3105, 0.0, 0.40, 0.0, 0.39, 0.0, 0.078]
A = [0.0] * 7

# (mass kg, radius m, z_start m, z_end m) of each link in the q = 0 pose (arm up).
CYLINDERS = [
    (2.35, 0.060, 0.110, 0.3105),  # link 1: base top to shoulder (joint 2)
    (2.35, 0.060, 0.3105, 0.5105),  # link 2: shoulder to mid upper arm
    (2.35, 0.060, 0.5105, 0.7105),  # link 3: mid upper arm to elbow (joint 4)
    (2.35, 0.060, 0.7105, 0.9105),  # link 4: elbow to mid forearm
    (1.60, 0.055, 0.9105, 1.1005),  # link 5: mid forearm to wrist (joint 6)
    (1.50, 0.050, 1.0505, 1.1505),  # link 6: wrist housing centred on joint 6
    (0.25, 0.040, 1.1505, 1.1785),  # link 7: flange disc with F/T sensor and tool
]
TOOL_TIP_IN_FLANGE = [0.0, 0.0, 0.045]  # ATI Mini45 (15.7 mm) plus a 30 mm probe


def dh(theta, d, a, alpha):
    ct, st, ca, sa = math.cos(theta), math.sin(theta), math.cos(alpha), math.sin(alpha)
    return np.array([[ct, -st * ca, st * sa, a * ct], [st, ct * ca, -ct * sa, a * st],
                     [0, sa, ca, d], [0, 0, 0, 1.0]])


def main():
    frames, t = [], np.eye(4)
    for i in range(7):
        t = t @ dh(0.0, D[i], A[i], ALPHA[i])
        frames.append(t.copy())
    links = []
    for i, (m, r, z0, z1) in enumerate(CYLINDERS):
        length = z1 - z0
        c_world = np.array([0.0, 0.0, 0.5 * (z0 + z1)])
        i_axial = 0.5 * m * r * r
        i_trans = m * (3 * r * r + length * length) / 12.0
        inertia_world = np.diag([i_trans, i_trans, i_axial])
        rot, pos = frames[i][:3, :3], frames[i][:3, 3]
        com = rot.T @ (c_world - pos)
        inertia = rot.T @ inertia_world @ rot
        clean = lambda x: 0.0 if abs(x) < 1e-12 else round(float(x), 9)
        links.append({
            "name": f"link{i + 1}",
            "mass": m,
            "com": [clean(x) for x in com],
            "inertia_about_com": {
                "xx": clean(inertia[0, 0]), "yy": clean(inertia[1, 1]), "zz": clean(inertia[2, 2]),
                "xy": clean(inertia[0, 1]), "xz": clean(inertia[0, 2]), "yz": clean(inertia[1, 2]),
            },
            "geometry": {"shape": "cylinder", "radius": r, "length": round(length, 6)},
        })
    deg = [170, 120, 170, 120, 170, 120, 170]
    params = {
        "name": "kuka_lwr4_nominal",
        "units": "SI: m, kg, kg m^2, rad, rad/s, N m",
        "convention": "standard DH: T_i = Rz(theta_i + q_i) Tz(d_i) Tx(a_i) Rx(alpha_i); "
                      "com and inertia_about_com in DH frame i",
        "gravity": [0.0, 0.0, -9.81],
        "dh": [{"a": A[i], "alpha": ALPHA_TEXT[i], "d": D[i], "theta_offset": 0.0} for i in range(7)],
        "flange_frame": "DH frame 7 (d_7 = 0.078 m is the flange)",
        "tool_tip_in_flange": TOOL_TIP_IN_FLANGE,
        "wrist_point": "origin of DH frame 5 (end of link 5)",
        "limits": {
            "position_deg": deg,
            "velocity_deg_s": [110, 110, 128, 128, 204, 184, 184],
            "torque_nm": [176, 176, 100, 100, 100, 38, 38],
        },
        "links": links,
    }
    print(json.dumps(params, indent=2))


if __name__ == "__main__":
    main()
