"""Lagrange model of the 13-DOF turntable-ladder chassis (MODEL.md) as CasADi expressions.

The builder works with casadi.SX (code generation, the Rust core) and casadi.MX (the CasADi CVODES
baseline of the benchmarks). Vehicle constants are a runtime input `g` (layout `G`, built by
`geometry_vector` from a parsed vehicle TOML), so one set of generated code runs any vehicle file.
"""

from __future__ import annotations

import math
from typing import Any

import casadi as ca

NQ = 13  # q = [dbeta_RR, dbeta_RL, dbeta_FR, dbeta_FL, phi1..phi4, psi1..psi4, z1]
NX = 26  # x = [q, qdot]
NP = 10  # p = [kL, kG, kT1, kT2, kT3, kB1, kB2, kB3, kWR, kWF]
NU = 3  # u = [Fz, Mx, My]
NY = 16  # y = [FO_RR..FO_FL, FW_RR..FW_FL, phi1..phi4, psi1..psi4]
NS = 4  # contact flags of the outriggers RR RL FR FL
NE = 40  # model extensions (CONTRACT.md)

GRAVITY = 9.81  # m/s^2, exactly (MODEL.md)
NAMES = ("RR", "RL", "FR", "FL")

# The model's vocabulary, emitted into the Rust layout (and checked against names.py by the tests).
PARAM_NAMES = ("kL", "kG", "kT1", "kT2", "kT3", "kB1", "kB2", "kB3", "kWR", "kWF")
Q_NAMES = (
    *(f"dbeta_{c}" for c in NAMES),
    *(f"phi{i}" for i in range(1, 5)),
    *(f"psi{i}" for i in range(1, 5)),
    "z1",
)
Y_NAMES = (
    *(f"FO_{c}" for c in NAMES),
    *(f"FW_{c}" for c in NAMES),
    *(f"phi{i}" for i in range(1, 5)),
    *(f"psi{i}" for i in range(1, 5)),
)
#: The extension vector e (CONTRACT.md): ten fields of four values, one per corner (RR RL FR FL),
#: in this order; `E[name]` is a field's first index.
E_FIELDS = (
    ("ground_outrigger", "ground height under each outrigger plate (m)"),
    ("ground_wheel", "ground height under each tyre (m)"),
    ("kG_factor", "factor on kG under each plate"),
    ("joint_k3", "cubic hinge stiffness of each outrigger (N m/rad^3)"),
    ("tyre_k3", "cubic stiffness of each tyre (N/m^3)"),
    ("hinge_factor", "factor on the hinge stiffness kL of each outrigger"),
    ("tyre_factor", "factor on each tyre's axle stiffness kWR / kWF"),
    ("hinge_damping_factor", "factor on the hinge damping dL of each outrigger"),
    ("ground_damping_factor", "factor on the ground damping dG under each plate"),
    ("tyre_damping_factor", "factor on each tyre's axle damping dWR / dWF"),
)
E = {name: 4 * i for i, (name, _) in enumerate(E_FIELDS)}
assert 4 * len(E_FIELDS) == NE


def _g_layout() -> dict[str, int]:
    """Offsets into the vehicle-constant vector g (mirrored as Rust constants in geometry.rs)."""
    lay: dict[str, int] = {}
    lay["LENGTHS"] = 0  # l1..l4 (m)
    lay["H"] = 4  # height offset of B4's origin (m)
    lay["BODY"] = 5  # four bodies B1..B4, BODY_STRIDE each
    lay["BODY_STRIDE"] = 13
    lay["BODY_MASS"] = 0  # kg
    lay["BODY_COM"] = 1  # 3, centre of mass in the body frame (m)
    lay["BODY_INERTIA"] = 4  # 9, inertia about the com, inertial axes, row-major (kg m^2)
    lay["OUTRIGGER"] = lay["BODY"] + 4 * lay["BODY_STRIDE"]  # RR RL FR FL
    lay["OUTRIGGER_STRIDE"] = 12
    lay["OUT_BODY_WEIGHT"] = 0  # 4, one-hot weight over the bodies B1..B4
    lay["OUT_SIGMA"] = 4  # -1 right, +1 left
    lay["OUT_PIVOT"] = 5  # 3, in the body frame (m)
    lay["OUT_LENGTH"] = 8  # pivot to ground contact (m)
    lay["OUT_BETA0"] = 9  # tilt without load (rad)
    lay["OUT_MASS"] = 10  # kg
    lay["OUT_COM_ALONG"] = 11  # pivot to the leg's centre of mass (m)
    lay["WHEEL"] = lay["OUTRIGGER"] + 4 * lay["OUTRIGGER_STRIDE"]  # RR RL FR FL
    lay["WHEEL_STRIDE"] = 9
    lay["WHEEL_BODY_WEIGHT"] = 0  # 4, one-hot weight over the bodies B1..B4
    lay["WHEEL_REAR"] = 4  # 1 rear axle (kWR, dWR), 0 front (kWF, dWF)
    lay["WHEEL_POINT"] = 5  # 3, in the body frame (m)
    lay["WHEEL_PRELOAD"] = 8  # tyre force at q = 0 (N)
    lay["DAMPING"] = lay["WHEEL"] + 4 * lay["WHEEL_STRIDE"]
    lay["D_L"] = lay["DAMPING"]  # N m s/rad
    lay["D_G"] = lay["DAMPING"] + 1  # N s/m
    lay["D_WR"] = lay["DAMPING"] + 2  # N s/m
    lay["D_WF"] = lay["DAMPING"] + 3  # N s/m
    lay["NG"] = lay["DAMPING"] + 4
    return lay


G = _g_layout()
NG = G["NG"]


def body_off(i: int, field: str) -> int:
    """Offset of `field` of chassis body i (0-based) in g."""
    return G["BODY"] + i * G["BODY_STRIDE"] + G[field]


def out_off(m: int, field: str) -> int:
    """Offset of `field` of outrigger m (0-based, RR RL FR FL) in g."""
    return G["OUTRIGGER"] + m * G["OUTRIGGER_STRIDE"] + G[field]


def wheel_off(j: int, field: str) -> int:
    """Offset of `field` of wheel j (0-based, RR RL FR FL) in g."""
    return G["WHEEL"] + j * G["WHEEL_STRIDE"] + G[field]


# ---------------------------------------------------------------------------------------------
# numeric g from a parsed vehicle file


def geometry_vector(vehicle: dict[str, Any]) -> list[float]:
    """The g vector of a vehicle TOML parsed with tomllib (no validation: the Rust core does it)."""
    gv = [0.0] * NG
    ch = vehicle["chassis"]
    for i in range(4):
        gv[G["LENGTHS"] + i] = float(ch["lengths"][i])
    gv[G["H"]] = float(ch["h"])
    for i, b in enumerate(ch["body"]):
        gv[body_off(i, "BODY_MASS")] = float(b["mass"])
        for k in range(3):
            gv[body_off(i, "BODY_COM") + k] = float(b["com"][k])
        for r in range(3):
            for c in range(3):
                gv[body_off(i, "BODY_INERTIA") + 3 * r + c] = float(b["inertia"][r][c])
    for m, o in enumerate(vehicle["outrigger"]):
        gv[out_off(m, "OUT_BODY_WEIGHT") + int(o["body"]) - 1] = 1.0
        gv[out_off(m, "OUT_SIGMA")] = -1.0 if o["side"] == "right" else 1.0
        for k in range(3):
            gv[out_off(m, "OUT_PIVOT") + k] = float(o["pivot"][k])
        gv[out_off(m, "OUT_LENGTH")] = float(o["length"])
        gv[out_off(m, "OUT_BETA0")] = math.radians(float(o["beta0_deg"]))
        gv[out_off(m, "OUT_MASS")] = float(o["mass"])
        gv[out_off(m, "OUT_COM_ALONG")] = float(o["com_along"])
    for j, w in enumerate(vehicle["wheel"]):
        gv[wheel_off(j, "WHEEL_BODY_WEIGHT") + int(w["body"]) - 1] = 1.0
        gv[wheel_off(j, "WHEEL_REAR")] = 1.0 if w["axle"] == "rear" else 0.0
        for k in range(3):
            gv[wheel_off(j, "WHEEL_POINT") + k] = float(w["point"][k])
        gv[wheel_off(j, "WHEEL_PRELOAD")] = float(w["preload"])
    d = vehicle["damping"]
    gv[G["D_L"]] = float(d["dL"])
    gv[G["D_G"]] = float(d["dG"])
    gv[G["D_WR"]] = float(d["dWR"])
    gv[G["D_WF"]] = float(d["dWF"])
    return gv


def nominal_p(vehicle: dict[str, Any]) -> list[float]:
    """The nominal stiffness p (10, MODEL.md order) of a parsed vehicle file."""
    s = vehicle["stiffness"]
    return [float(v) for v in [s["kL"], s["kG"], *s["kT"], *s["kB"], s["kWR"], s["kWF"]]]


# ---------------------------------------------------------------------------------------------
# kinematics (MODEL.md sec. 3)


def _vec(*xs: Any) -> Any:
    return ca.vertcat(*xs)


def rotation(phi: Any, psi: Any) -> Any:
    """R = Ry_lin(psi) Rx_lin(phi) (eqs. 4-6)."""
    ry = ca.vertcat(ca.horzcat(1, 0, psi), ca.horzcat(0, 1, 0), ca.horzcat(-psi, 0, 1))
    rx = ca.vertcat(ca.horzcat(1, 0, 0), ca.horzcat(0, 1, -phi), ca.horzcat(0, phi, 1))
    return ca.mtimes(ry, rx)


def angular_velocity(rot: Any, q: Any, qd: Any) -> Any:
    """omega from Omega = dR/dt R^T (eqs. 9-10), dR/dt = dR/dq qdot."""
    rdot = ca.reshape(ca.jtimes(ca.vec(rot), q, qd), 3, 3)
    om = ca.mtimes(rdot, rot.T)
    return 0.5 * _vec(om[2, 1] - om[1, 2], om[0, 2] - om[2, 0], om[1, 0] - om[0, 1])


def angular_velocity_closed_form(phi: Any, psi: Any, phid: Any, psid: Any) -> Any:
    """MODEL.md's closed form, for the check in `check_kinematics`."""
    return _vec(phid, psid * (1 + phi**2 / 2), -psi * phid)


def body_origins(q: Any, gv: Any) -> list[Any]:
    """r_1..r_4 (eq. 7, with sin)."""
    l1, l2, l3, l4 = (gv[G["LENGTHS"] + i] for i in range(4))
    h = gv[G["H"]]
    psi1, psi2, psi3, psi4 = (q[8 + i] for i in range(4))
    z1 = q[12]
    s1, s2, s3, s4 = ca.sin(psi1), ca.sin(psi2), ca.sin(psi3), ca.sin(psi4)
    return [
        _vec(0, 0, z1),
        _vec(-l1 / 2 - l2 / 2, 0, z1 + l1 / 2 * s1 + l2 / 2 * s2),
        _vec(l1 / 2 + l3 / 2, 0, z1 - l1 / 2 * s1 - l3 / 2 * s3),
        _vec(l1 / 2 + l3 + l4 / 2, 0, z1 + h - l1 / 2 * s1 - l3 * s3 - l4 / 2 * s4),
    ]


def _selected_frame(q: Any, gv: Any, w0: int) -> tuple[Any, Any]:
    """Origin and rotation of the body picked by the one-hot weights g[w0:w0+4] (exact, one-hot)."""
    ws = [gv[w0 + b] for b in range(4)]
    origins = body_origins(q, gv)
    r = sum((ws[b] * origins[b] for b in range(1, 4)), ws[0] * origins[0])
    phi = sum((ws[b] * q[4 + b] for b in range(1, 4)), ws[0] * q[4])
    psi = sum((ws[b] * q[8 + b] for b in range(1, 4)), ws[0] * q[8])
    return r, rotation(phi, psi)


def _leg_direction(sigma: Any, beta: Any) -> Any:
    return _vec(0, sigma * ca.cos(beta), -ca.sin(beta))


def points(q: Any, gv: Any) -> dict[str, list[Any]]:
    """Positions (inertial) of the feet, the leg centres of mass and the wheel points."""
    feet, legs = [], []
    for m in range(4):
        r, rot = _selected_frame(q, gv, out_off(m, "OUT_BODY_WEIGHT"))
        sigma = gv[out_off(m, "OUT_SIGMA")]
        pivot = _vec(*(gv[out_off(m, "OUT_PIVOT") + k] for k in range(3)))
        d = _leg_direction(sigma, gv[out_off(m, "OUT_BETA0")] + q[m])
        feet.append(r + ca.mtimes(rot, pivot + gv[out_off(m, "OUT_LENGTH")] * d))
        legs.append(r + ca.mtimes(rot, pivot + gv[out_off(m, "OUT_COM_ALONG")] * d))
    wheels = []
    for j in range(4):
        r, rot = _selected_frame(q, gv, wheel_off(j, "WHEEL_BODY_WEIGHT"))
        c = _vec(*(gv[wheel_off(j, "WHEEL_POINT") + k] for k in range(3)))
        wheels.append(r + ca.mtimes(rot, c))
    return {"feet": feet, "legs": legs, "wheels": wheels}


# ---------------------------------------------------------------------------------------------
# the model


def build(sym: Any = ca.SX, flags_symbolic: bool = True) -> dict[str, Any]:
    """All expressions of the model, keyed by name, plus the input symbols.

    Inputs: q, qd, u, p, e, s (only with flags_symbolic), g, a (the vector of mass_times_jac).
    With flags_symbolic=False the contact flags are `if_else(gap_O < 0, 1, 0)` (eq. 22), as a
    CasADi user would write them; s is then absent from the inputs.
    """
    q = sym.sym("q", NQ)
    qd = sym.sym("qd", NQ)
    u = sym.sym("u", NU)
    p = sym.sym("p", NP)
    e = sym.sym("e", NE)
    gv = sym.sym("g", NG)
    a = sym.sym("a", NQ)
    k_l, k_g = p[0], p[1]
    k_t = [p[2], p[3], p[4]]
    k_b = [p[5], p[6], p[7]]
    k_wr, k_wf = p[8], p[9]
    fz, mx, my = u[0], u[1], u[2]

    origins = body_origins(q, gv)
    rots = [rotation(q[4 + i], q[8 + i]) for i in range(4)]
    omegas = [angular_velocity(rots[i], q, qd) for i in range(4)]
    pts = points(q, gv)
    pts0 = points(sym.zeros(NQ, 1), gv)

    # contact gaps (negative = compressed), with the extensions' ground heights
    gap_o = _vec(
        *(pts["feet"][m][2] - pts0["feet"][m][2] - e[E["ground_outrigger"] + m] for m in range(4))
    )
    gap_w = _vec(
        *(pts["wheels"][j][2] - pts0["wheels"][j][2] - e[E["ground_wheel"] + j] for j in range(4))
    )
    jac_o = ca.jacobian(gap_o, q)
    jac_w = ca.jacobian(gap_w, q)
    gapdot_o = ca.mtimes(jac_o, qd)
    gapdot_w = ca.mtimes(jac_w, qd)
    if flags_symbolic:
        s = sym.sym("s", NS)
    else:
        s = _vec(*(ca.if_else(gap_o[m] < 0, 1, 0) for m in range(4)))

    # the 8 bodies (eq. 15): 4 chassis bodies + 4 outrigger legs, (mass, inertia, com, omega)
    bodies = []
    for i in range(4):
        com = _vec(*(gv[body_off(i, "BODY_COM") + k] for k in range(3)))
        inertia = ca.reshape(
            _vec(*(gv[body_off(i, "BODY_INERTIA") + k] for k in range(9))), 3, 3
        ).T  # row-major in g
        pos = origins[i] + ca.mtimes(rots[i], com)
        bodies.append((gv[body_off(i, "BODY_MASS")], inertia, pos, omegas[i]))
    for m in range(4):
        mass = gv[out_off(m, "OUT_MASS")]
        length = gv[out_off(m, "OUT_LENGTH")]
        sigma = gv[out_off(m, "OUT_SIGMA")]
        ws = [gv[out_off(m, "OUT_BODY_WEIGHT") + b] for b in range(4)]
        # omega_leg = omega_b + (first column of R_b)(-sigma dbetadot_m)
        om_b = sum((ws[b] * omegas[b] for b in range(1, 4)), ws[0] * omegas[0])
        col_b = sum((ws[b] * rots[b][:, 0] for b in range(1, 4)), ws[0] * rots[0][:, 0])
        om = om_b + col_b * (-sigma * qd[m])
        d0 = _leg_direction(sigma, gv[out_off(m, "OUT_BETA0")])
        inertia = mass * length**2 / 12 * (sym.eye(3) - ca.mtimes(d0, d0.T))
        bodies.append((mass, inertia, pts["legs"][m], om))

    t_kin = 0
    v_pot = 0
    mass_matrix = sym.zeros(NQ, NQ)
    coriolis = sym.zeros(NQ, 1)
    for mass, inertia, pos, om in bodies:
        jv = ca.jacobian(pos, q)
        vel = ca.mtimes(jv, qd)
        jw = ca.jacobian(om, qd)
        t_kin += 0.5 * mass * ca.dot(vel, vel) + 0.5 * ca.dot(om, ca.mtimes(inertia, om))
        v_pot += mass * GRAVITY * pos[2]
        # Lagrange's d/dt dT/dqd - dT/dq = M qdd + coriolis, body by body: for the translation
        # the terms in dJ/dq cancel (J is a gradient), leaving m J^T (dJ/dt qd).
        mass_matrix += mass * ca.mtimes(jv.T, jv) + ca.mtimes([jw.T, inertia, jw])
        acc0 = ca.jtimes(vel, q, qd)
        jw_dot = ca.reshape(ca.jtimes(ca.vec(jw), q, qd), 3, NQ)
        h = ca.mtimes(inertia, om)
        coriolis += mass * ca.mtimes(jv.T, acc0)
        coriolis += ca.mtimes([jw.T, inertia, ca.mtimes(jw_dot, qd)])
        coriolis += ca.mtimes((jw_dot - ca.jacobian(om, q)).T, h)

    # potential energy (eqs. 16-17, 22) with the extensions
    # each tyre's factor on its axle's stiffness (about the preloaded state)
    kw = [
        (gv[wheel_off(j, "WHEEL_REAR")] * k_wr + (1 - gv[wheel_off(j, "WHEEL_REAR")]) * k_wf)
        * e[E["tyre_factor"] + j]
        for j in range(4)
    ]
    # each tyre's factor on its axle's damping dWR or dWF
    dw = [
        (
            gv[wheel_off(j, "WHEEL_REAR")] * gv[G["D_WR"]]
            + (1 - gv[wheel_off(j, "WHEEL_REAR")]) * gv[G["D_WF"]]
        )
        * e[E["tyre_damping_factor"] + j]
        for j in range(4)
    ]
    kg = [k_g * e[E["kG_factor"] + m] for m in range(4)]
    preload = [gv[wheel_off(j, "WHEEL_PRELOAD")] for j in range(4)]
    # that outrigger's factors on the hinge damping dL and the ground damping dG under its plate
    d_l = [gv[G["D_L"]] * e[E["hinge_damping_factor"] + m] for m in range(4)]
    d_g = [gv[G["D_G"]] * e[E["ground_damping_factor"] + m] for m in range(4)]
    for m in range(4):
        v_pot += s[m] * 0.5 * kg[m] * gap_o[m] ** 2
        # that outrigger's factor on the hinge stiffness kL, and its cubic hinge stiffness
        factor, k3 = e[E["hinge_factor"] + m], e[E["joint_k3"] + m]
        v_pot += 0.5 * k_l * factor * q[m] ** 2 + k3 / 4 * q[m] ** 4
    for j in range(4):
        k3 = e[E["tyre_k3"] + j]
        v_pot += 0.5 * kw[j] * gap_w[j] ** 2 - preload[j] * gap_w[j] + k3 / 4 * gap_w[j] ** 4
    phi = [q[4 + i] for i in range(4)]
    psi = [q[8 + i] for i in range(4)]
    for k, (i, j) in enumerate(((1, 0), (2, 0), (3, 2))):
        v_pot += 0.5 * k_t[k] * (phi[i] - phi[j]) ** 2
        v_pot += 0.5 * k_b[k] * (psi[i] - psi[j]) ** 2

    # generalised non-conservative forces (eq. 14)
    tau = ca.mtimes(ca.jacobian(origins[0], q).T, _vec(0, 0, fz))
    tau += ca.mtimes(ca.jacobian(omegas[0], qd).T, _vec(mx, my, 0))
    tau -= ca.mtimes(jac_o.T, s * _vec(*d_g) * gapdot_o)
    tau -= ca.mtimes(jac_w.T, _vec(*dw) * gapdot_w)
    tau -= _vec(*(d_l[m] * qd[m] for m in range(4)), sym.zeros(9, 1))

    # Lagrange (eq. 12): M qdd = tau - dV/dq - (dM/dt qd - dT/dq)
    rhs = tau - ca.gradient(v_pot, q) - coriolis

    # outputs (eq. 18)
    fo = _vec(*(s[m] * (-kg[m] * gap_o[m] - d_g[m] * gapdot_o[m]) for m in range(4)))
    fw = _vec(
        *(
            preload[j]
            - kw[j] * gap_w[j]
            - dw[j] * gapdot_w[j]
            - e[E["tyre_k3"] + j] * gap_w[j] ** 3
            for j in range(4)
        )
    )
    y = ca.vertcat(fo, fw, q[4:12])

    return {
        "q": q,
        "qd": qd,
        "u": u,
        "p": p,
        "e": e,
        "s": s,
        "g": gv,
        "a": a,
        "T": t_kin,
        "V": v_pot,
        "tau": tau,
        "M": mass_matrix,
        "rhs": rhs,
        "coriolis": coriolis,
        "y": y,
        "gap_o": gap_o,
        "gapdot_o": gapdot_o,
        "gap_w": gap_w,
        "gapdot_w": gapdot_w,
        "omegas": omegas,
        "rotations": rots,
    }


def check_kinematics(model: dict[str, Any], n: int = 5, seed: int = 1) -> float:
    """Largest difference of omega from Omega against MODEL.md's closed form at random states."""
    import random

    rnd = random.Random(seed)
    q, qd = model["q"], model["qd"]
    closed = [
        angular_velocity_closed_form(q[4 + i], q[8 + i], qd[4 + i], qd[8 + i]) for i in range(4)
    ]
    f = ca.Function("omega_check", [q, qd], [ca.vertcat(*model["omegas"]) - ca.vertcat(*closed)])
    worst = 0.0
    for _ in range(n):
        qv = [rnd.uniform(-0.3, 0.3) for _ in range(NQ)]
        qdv = [rnd.uniform(-1, 1) for _ in range(NQ)]
        worst = max(worst, float(ca.norm_inf(f(qv, qdv))))
    return worst


def check_lagrange(model: dict[str, Any], n: int = 5, seed: int = 2) -> float:
    """Largest relative difference of M and the velocity terms against the textbook Lagrange form.

    M = d^2T/dqd^2 and dM/dt qd - dT/dq = d(dT/dqd)/dq qd - dT/dq, by AD of T, at random states
    and vehicle constants (random one-hot body choices).
    """
    import random

    rnd = random.Random(seed)
    q, qd, gv, t_kin = model["q"], model["qd"], model["g"], model["T"]
    dt_dqd = ca.gradient(t_kin, qd)
    m_ref = ca.jacobian(dt_dqd, qd)
    c_ref = ca.jtimes(dt_dqd, q, qd) - ca.gradient(t_kin, q)
    f = ca.Function(
        "lagrange_check",
        [q, qd, gv],
        [model["M"] - m_ref, model["coriolis"] - c_ref, m_ref, c_ref],
    )
    worst = 0.0
    for _ in range(n):
        gval = [rnd.uniform(0.5, 2.0) for _ in range(NG)]
        for base in [out_off(m, "OUT_BODY_WEIGHT") for m in range(4)] + [
            wheel_off(j, "WHEEL_BODY_WEIGHT") for j in range(4)
        ]:
            b = rnd.randrange(4)
            for k in range(4):
                gval[base + k] = 1.0 if k == b else 0.0
        for i in range(4):  # inertia tensors are symmetric
            k0 = body_off(i, "BODY_INERTIA")
            for r in range(3):
                for c in range(r):
                    gval[k0 + 3 * r + c] = gval[k0 + 3 * c + r]
        qv = [rnd.uniform(-0.05, 0.05) for _ in range(NQ)]
        qdv = [rnd.uniform(-1, 1) for _ in range(NQ)]
        dm, dc, mr, cr = f(qv, qdv, gval)
        worst = max(
            worst,
            float(ca.norm_inf(dm)) / float(ca.norm_inf(mr)),
            float(ca.norm_inf(dc)) / float(ca.norm_inf(cr)),
        )
    return worst
