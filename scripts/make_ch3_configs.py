#!/usr/bin/env python3
"""Writes the Chapter 3 scenarios (the deploying clamshell satellite) into configs/:

  ch3_a_smc.json, ch3_b_cimsmc.json, ch3_c_tvimsmc.json, ch3_d_sqc2s_small.json,
  ch3_e_sqc2s_large.json, and ch3_b_cimsmc_thesis_form.json ((b) with plant.form varying_inertia).

They describe the spacecraft of the C++ defaults (common/include/ffsr/deploying.hpp:
DeployingSatelliteParams with OpeningSide::Zenith, DcMotorParams, OrbitParams, EnvironmentParams,
ReactionWheelParams, WheelPyramidParams; docs/results-chapter3.md, Decisions). The geometry is
recomputed here with the formulas of common/src/deploying_model.cpp and checked against them
before anything is written: the hinge description must give trailing_half_offset(delta) and
trailing_half_rotation(delta) for every delta, and the faces must give windward_faces(delta).

Run from the project root: /usr/bin/python3 scripts/make_ch3_configs.py
"""
import json
import math
import os
import re
import sys

# --- DeployingSatelliteParams (spec 03 §4.5) -----------------------------------------------------
A_LEN, B_HGT, L_WID = 6.0, 1.0, 3.0          # a (X), b (Z), l (Y), m
HALF_MASS = 1828.2                           # m1 = m2, kg
HALF_INERTIA = [9051.5, 10423.1, 7610.4]     # each half about its CM, its own axes, kg m^2
DEPLOY_DURATION_S = 4000.0                   # DeployProfile: 0 -> 180 deg over 0-4000 s

# --- WheelPyramidParams, ReactionWheelParams, DcMotorParams (Table 3.2) ---------------------------
ALPHA_DEG, BETA_DEG = 45.0, 54.74
WHEEL_SPIN_INERTIA = 0.1                     # the effective J_w (Decisions §11.1)
WHEEL_TRANSVERSE_INERTIA = 0.05
MOTOR = {"resistance_ohm": 1.3, "inductance_H": 1e-4, "torque_constant_Nm_A": 0.031,
         "velocity_constant_V_s": 0.031, "damping_Nms": 0, "voltage_limit_V": 12,
         "current_loop_bandwidth_hz": 1000, "acr_anti_windup": True}

# --- OrbitParams, EnvironmentParams (Table 3.3) ---------------------------------------------------
ORBIT = {"altitude_m": 470e3, "earth_radius_m": 6378.137e3, "inclination_deg": 83,
         "rate_rad_s": 0.0011, "time_since_ascending_node_s": 0}
DENSITY, EARTH_DIPOLE = 1.14e-12, 7.9e15

INITIAL_EULER_DEG = [5, 3, -5]               # [phi, theta, psi], the 3-2-1 sequence (spec §8)
Q0_DECISIONS = [0.044704, 0.024225, -0.044704, 0.997706]  # docs/results-chapter3.md, §11.4

# --- small linear algebra -------------------------------------------------------------------------


def matvec(M, v):
    return [sum(M[i][k] * v[k] for k in range(3)) for i in range(3)]


def matmul(A, B):
    return [[sum(A[i][k] * B[k][j] for k in range(3)) for j in range(3)] for i in range(3)]


def transpose(M):
    return [[M[j][i] for j in range(3)] for i in range(3)]


def add(u, v):
    return [x + y for x, y in zip(u, v)]


def scale(s, v):
    return [s * x for x in v]


def rot_x(t):
    c, s = math.cos(t), math.sin(t)
    return [[1, 0, 0], [0, c, -s], [0, s, c]]


def rot_y(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, 0, s], [0, 1, 0], [-s, 0, c]]


def rot_z(t):
    c, s = math.cos(t), math.sin(t)
    return [[c, -s, 0], [s, c, 0], [0, 0, 1]]


def mirror(v):  # the zenith opening is the printed geometry mirrored in the X-Y plane
    return [v[0], v[1], -v[2]]


def mirror_m(M):  # diag(1,1,-1) M diag(1,1,-1)
    m = [1, 1, -1]
    return [[m[i] * M[i][j] * m[j] for j in range(3)] for i in range(3)]


def close(u, v, tol=1e-12):
    flat = lambda x: [y for row in x for y in row] if isinstance(x[0], list) else x
    return all(abs(p - q) <= tol * max(1.0, abs(q)) for p, q in zip(flat(u), flat(v)))


# --- the C++ formulas (common/src/deploying_model.cpp), as printed there ---------------------------


def printed_geometry(a, b, angle):
    """printed_geometry(): r (CM of B2 from CM of B1) and R_bb' for the nadir opening."""
    c, s = math.cos(angle), math.sin(angle)
    r = [-a / 2 + a / 2 * c - b / 2 * s, 0.0, b / 2 + a / 2 * s + b / 2 * c]
    R = [[c, 0, -s], [0, 1, 0], [s, 0, c]]
    return r, R


def trailing_half_offset(angle):   # OpeningSide::Zenith
    return mirror(printed_geometry(A_LEN, B_HGT, angle)[0])


def trailing_half_rotation(angle):  # OpeningSide::Zenith
    return mirror_m(printed_geometry(A_LEN, B_HGT, angle)[1])


def windward_faces(angle):
    """windward_faces(): [(centre from the system CM, normal, area)] in B1 axes, zenith opening."""
    r, R = printed_geometry(A_LEN, B_HGT, angle)
    cm = scale(HALF_MASS / (2 * HALF_MASS), r)
    b1, b2 = scale(-1, cm), add(r, scale(-1, cm))
    a, b, l = A_LEN, B_HGT, L_WID
    faces = [(add(b1, [a / 2, 0, 0]), [1, 0, 0], b * l),
             (add(b2, matvec(R, [a / 2, 0, 0])), matvec(R, [1, 0, 0]), b * l),
             (add(b2, matvec(R, [0, 0, -b / 2])), matvec(R, [0, 0, -1]), a * l)]
    return [(mirror(c), mirror(n), area) for c, n, area in faces]


def wheel_distribution_matrix(alpha, beta):
    """wheel_distribution_matrix(): column i is wheel i's spin axis in body axes."""
    ca, sa, cb, sb = math.cos(alpha), math.sin(alpha), math.cos(beta), math.sin(beta)
    return [[ca * sb, -ca * sb, -ca * sb, ca * sb],
            [sa * sb, sa * sb, -sa * sb, -sa * sb],
            [cb, cb, cb, cb]]


# --- the scenario's description of the same spacecraft ---------------------------------------------

HINGE_FROM_BASE_COM = [-A_LEN / 2, 0.0, -B_HGT / 2]   # B1's hinge edge, zenith side
HINGE_AXIS = [0, 1, 0]                                # B2 turns by +delta about +Y
COM_FROM_HINGE = [A_LEN / 2, 0.0, -B_HGT / 2]         # B2's CM from the hinge at delta = 0

BASE_FACES = [{"centre_m": [A_LEN / 2, 0, 0], "normal": [1, 0, 0], "area_m2": B_HGT * L_WID}]
TRAILING_FACES = [  # B2's own frame, from B2's CM: its +X face and its inner (+Z, against B1) face
    {"centre_m": [A_LEN / 2, 0, 0], "normal": [1, 0, 0], "area_m2": B_HGT * L_WID},
    {"centre_m": [0, 0, B_HGT / 2], "normal": [0, 0, 1], "area_m2": A_LEN * L_WID},
]


def check_geometry():
    """The hinge and faces above reproduce the C++ model at every angle."""
    for k in range(0, 181, 5):
        d = math.radians(k)
        R = rot_y(d)  # the active rotation about HINGE_AXIS = +Y by delta
        assert close(R, trailing_half_rotation(d)), f"rotation at {k} deg"
        offset = add(HINGE_FROM_BASE_COM, matvec(R, COM_FROM_HINGE))
        assert close(offset, trailing_half_offset(d)), f"offset at {k} deg: {offset} vs {trailing_half_offset(d)}"
        cm = scale(0.5, offset)  # system CM from B1's CM (equal halves, (A.2))
        ours = [(add(scale(-1, cm), f["centre_m"]), f["normal"], f["area_m2"]) for f in BASE_FACES]
        ours += [(add(add(offset, scale(-1, cm)), matvec(R, f["centre_m"])), matvec(R, f["normal"]), f["area_m2"])
                 for f in TRAILING_FACES]
        ref = windward_faces(d)
        assert len(ours) == len(ref)
        for (c, n, area), (rc, rn, rarea) in zip(ours, ref):
            assert close(c, rc) and close(n, rn) and abs(area - rarea) < 1e-12, f"faces at {k} deg"


def check_initial_attitude():
    """base_attitude() for "ZYX" is Rz(c) Ry(b) Rx(a) (plant_model.cpp): R_ob of the 3-2-1 sequence,
    whose quaternion (3.4) is the q0 of the Decisions."""
    phi, theta, psi = (math.radians(x) for x in INITIAL_EULER_DEG)
    R_ob = matmul(rot_z(psi), matmul(rot_y(theta), rot_x(phi)))
    R_bo = transpose(R_ob)
    eta = math.sqrt(1 + R_bo[0][0] + R_bo[1][1] + R_bo[2][2]) / 2
    # (3.4): R_bo - R_bo' = -4 eta S(eps)
    eps = [(R_bo[1][2] - R_bo[2][1]) / (4 * eta), (R_bo[2][0] - R_bo[0][2]) / (4 * eta),
           (R_bo[0][1] - R_bo[1][0]) / (4 * eta)]
    q = eps + [eta]
    assert all(abs(x - y) < 1e-6 for x, y in zip(q, Q0_DECISIONS)), f"q0 {q} vs {Q0_DECISIONS}"


def wheel_axes():
    A = wheel_distribution_matrix(math.radians(ALPHA_DEG), math.radians(BETA_DEG))
    axes = [[A[r][c] for r in range(3)] for c in range(4)]
    for ax in axes:
        assert abs(math.hypot(*ax) - 1) < 1e-12
    return axes


def scenario(name, attitude_type, attitude_params=None, form=None):
    attitude = {"id": "attitude", "type": attitude_type}
    if attitude_params:
        attitude["params"] = attitude_params
    plant = {"integrator": "RungeKuttaMerson", "accuracy": 1e-8}
    if form:
        plant = {"form": form, **plant}
    return {
        "name": name,
        "dt_s": 0.1,
        "max_time_s": DEPLOY_DURATION_S,
        "robot": {
            "base": {"mass_kg": HALF_MASS, "inertia_kgm2": HALF_INERTIA, "faces": BASE_FACES},
            "appendages": [{
                "name": "trailing_half", "mass_kg": HALF_MASS, "inertia_kgm2": HALF_INERTIA,
                "hinge_from_base_com_m": HINGE_FROM_BASE_COM, "hinge_axis": HINGE_AXIS,
                "com_from_hinge_m": COM_FROM_HINGE,
                "profile": {"shape": "smooth", "start_s": 0, "duration_s": DEPLOY_DURATION_S,
                            "initial_angle_deg": 0, "final_angle_deg": 180},
                "faces": TRAILING_FACES}],
            "wheels": [{"axis": ax, "mass_kg": 0, "spin_inertia_kgm2": WHEEL_SPIN_INERTIA,
                        "transverse_inertia_kgm2": WHEEL_TRANSVERSE_INERTIA, "torque_limit_Nm": 0,
                        "speed_limit_rad_s": 0, "motor": MOTOR} for ax in wheel_axes()],
            "magnetorquers": {},
        },
        "environment": {
            "orbit": ORBIT, "gravity_gradient": True, "aerodynamics": True, "atmospheric_density_kg_m3": DENSITY,
            "magnetic_field": True, "earth_dipole_T_m3": EARTH_DIPOLE,
        },
        "initial_state": {
            "attitude_reference": "orbit",
            "base_attitude_deg": INITIAL_EULER_DEG,
            "euler_sequence": "ZYX",
            "base_angular_velocity_rad_s": [0, 0, 0],
            "wheel_speeds_rad_s": [0, 0, 0, 0],
            "zero_total_momentum": False,
        },
        "plant": plant,
        "controllers": [attitude, {"id": "unloading", "type": "magnetic_unloading", "params": {"gain": [0.001]}}],
        "channels": {"wheels": {"fault_policy": "abort"}, "magnetorquers": {"fault_policy": "abort"}},
        "phases": [{"name": "deploy", "assign": {"wheels": "attitude", "magnetorquers": "unloading"},
                    "exits": [{"to": "end", "after_s": DEPLOY_DURATION_S}]}],
        "runtime": {"step_timeout_s": 2.0, "start_timeout_s": 30, "domain_id": 0},
    }


SCENARIOS = {
    "ch3_a_smc": scenario("ch3_a_smc", "ch3_smc"),
    "ch3_b_cimsmc": scenario("ch3_b_cimsmc", "ch3_cimsmc"),
    "ch3_c_tvimsmc": scenario("ch3_c_tvimsmc", "ch3_tvimsmc"),
    "ch3_d_sqc2s_small": scenario("ch3_d_sqc2s_small", "ch3_sqc2s", {"delta_bar_Nm": [0.005, 0.005, 0.005]}),
    "ch3_e_sqc2s_large": scenario("ch3_e_sqc2s_large", "ch3_sqc2s", {"delta_bar_Nm": [5, 5, 5]}),
    "ch3_b_cimsmc_thesis_form": scenario("ch3_b_cimsmc_thesis_form", "ch3_cimsmc", form="varying_inertia"),
}


def number(v):
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int) or (v == int(v) and abs(v) < 1e7):
        return str(int(v))
    text = "{:.15g}".format(v)
    if float(text) != v:
        text = repr(v)  # the shortest text that reads back as v
    return re.sub(r"e\+?(-?)0*(\d)", r"e\1\2", text)  # 1e-08 -> 1e-8, 7.9e+15 -> 7.9e15


def compact(v):
    if isinstance(v, dict):
        return "{" + ", ".join(json.dumps(k) + ": " + compact(x) for k, x in v.items()) + "}"
    if isinstance(v, list):
        return "[" + ", ".join(compact(x) for x in v) + "]"
    return json.dumps(v) if isinstance(v, str) else number(v)


def dumps(obj, indent=0, used=0, width=100):
    """JSON with every value that fits in `width` columns on one line, as the other configs are written.
    `used`: the columns the line already holds before the value."""
    one = compact(obj)
    if used + len(one) <= width or not isinstance(obj, (dict, list)) or not obj:
        return one
    pad = " " * (indent + 2)
    if isinstance(obj, dict):
        items = []
        for k, x in obj.items():
            head = pad + json.dumps(k) + ": "
            items.append(head + dumps(x, indent + 2, len(head), width))
    else:
        items = [pad + dumps(x, indent + 2, len(pad), width) for x in obj]
    open_, close_ = ("{", "}") if isinstance(obj, dict) else ("[", "]")
    return open_ + "\n" + ",\n".join(items) + "\n" + " " * indent + close_


def main():
    check_geometry()
    check_initial_attitude()
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    for name, s in SCENARIOS.items():
        path = os.path.join(root, "configs", name + ".json")
        with open(path, "w") as f:
            f.write(dumps(s) + "\n")
        print("wrote", os.path.relpath(path, root))
    return 0


if __name__ == "__main__":
    sys.exit(main())
