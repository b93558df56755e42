"""Assembly of the generalised forces and the implicit-step residual and Jacobian (numba).

Body index layout (one flat state, a view per body)::

    [anchor] -j0- seg 0 -j1- seg 1 - ... - seg N-1 =bridle(12 lines)= balloon (body N)

``j0`` is the ground joint (spherical or clamped), ``j1 .. j{N-1}`` are the bushings (or
spherical joints) between segments; the confluence point is the top end of seg N-1.
Every body carries position ``r`` (world, m), quaternion ``q`` (w, x, y, z; body to
world), linear velocity ``v`` (world, m/s) and angular velocity ``w`` (body frame, rad/s).
Segment body frames have +z along the segment from its lower to its upper end.

Generalised forces per body are ``F[b, 0:3]`` (world force, N) and ``F[b, 3:6]`` (torque
in the body frame, N m). Each body couples only to its neighbours, so the Newton matrix is
block-tridiagonal with 6x6 blocks (:mod:`.blocktri`).

The force laws live in the module of their concept, compiled functions that
:func:`forces` calls for every body: segment weight, buoyancy, drag and dead loads in
:mod:`.tether`, ground contact in :mod:`.ground`, the joints in :mod:`.bushing`, the lines
in :mod:`.bridle`, the balloon's buoyancy in :mod:`.balloon` and its aerodynamics in
:mod:`.aerodynamics`. This module owns the flat parameter (``SP_*``) and diagnostics
(``AUX_*``) vectors, unpacks them for those laws and adds their wrenches to the bodies.

The laws are compiled with ``inline='always'`` and pass vectors, quaternions and 3x3
matrices as tuples (:mod:`.rotations`), so numba inlines them into the assembly and one
compiled residual call visits every body with its state in registers. :func:`forces`
walks the chain once from the anchor up, carrying the lower body of each joint, and
writes a segment's wrench once the joint above it is done. At N = 320 this takes the
assembly from 64 to 19 us: an array view per body and joint (``Rw[a]``, ``q[a]``) and
adding each joint's wrench into both bodies in place cost more than the arithmetic.
"""

from __future__ import annotations

import math

from numba import njit

from .aerodynamics import lateral_load, longitudinal_load
from .balloon import buoyancy, buoyancy_potential
from .bridle import line_potential, line_tension
from .bushing import joint_deflection, joint_potential, joint_wrench
from .ground import contact_force, contact_potential
from .rotations import (
    IDENTITY,
    QUAT_IDENTITY,
    add,
    add_row3,
    column,
    cross,
    mat3,
    quat_exp,
    quat_matrix,
    quat_mul,
    rot,
    rot_t,
    row3,
    row4,
    row6,
    scale,
    set_mat3,
    set_row3,
    sub,
)
from .tether import segment_force, segment_potential

# Let LLVM fuse multiply-adds in the assembly (7 % faster; results change in the last
# bits only). No other fast-math flag: they would let the compiler assume no NaN or
# infinity, which the Newton iteration relies on seeing.
CONTRACT = {'contract'}

# Indices into the scalar parameter vector ``sp``.
SP_L = 0  # segment length [m]
SP_RHO = 1  # air density [kg/m^3]
SP_G = 2  # gravity [m/s^2]
SP_CDT = 3  # cable cross-flow drag coefficient
SP_CFT = 4  # cable tangential drag coefficient
SP_KB = 5  # ground stiffness [Pa/m]
SP_CB = 6  # ground damping [Pa s/m]
SP_MU = 7  # ground friction coefficient
SP_VEPS = 8  # friction regularisation speed [m/s]
SP_HAS_BALLOON = 9  # 1.0 when body N is the balloon
SP_BVOL = 10  # balloon volume [m^3]
SP_BAREA = 11  # balloon reference area [m^2]
SP_BLEN = 12  # balloon reference length [m]
SP_ALIM = 13  # angle-of-attack clamp [deg]
SP_VLIM = 14  # aerodynamic fit speed limit [m/s]
SP_AERO = 15  # 9 values: C_D (c2, c1, c0), C_L (c2, c1, c0), C_ma (c2, c1, c0)
SP_CB_OFF = 24  # 3 values: centre of buoyancy in the body frame [m]
SP_DIST = 27  # 3 values: distributed dead load [N/m], world
SP_TIP = 30  # 3 values: tip dead load [N], world (no balloon)
SP_LATERAL = 33  # 1.0: side force and yaw moment mirrored from the lift and pitch fits
SP_TENSION_ONLY = 34  # 1.0: joints j1 .. j{N-1} carry no axial spring force when slack
SP_LBOT = 35  # length of the bottom segment, seg 0 [m] (= SP_L unless a winch changes it)
SP_LBOT_RATE = 36  # its rate of change [m/s] (the winch's line speed; 0 without one)
SP_SIZE = 37

# Indices into the aerodynamic diagnostics vector ``aux``.
AUX_ALPHA_DEG = 0  # angle of attack used by the fits (after clamping) [deg]
AUX_ALPHA_RAW_DEG = 1  # angle of attack before clamping [deg]
AUX_SPEED = 2  # air speed relative to the balloon [m/s]
AUX_CL = 3
AUX_CD = 4
AUX_CM = 5
AUX_OUT_OF_RANGE = 6  # 1.0 when alpha was clamped or speed exceeded the fit range
AUX_BETA_DEG = 7  # sideslip used by the mirrored lateral fits (nose left of the flow +) [deg]
AUX_SIZE = 8

NDOF = 6  # degrees of freedom per body


@njit(cache=True, fastmath=CONTRACT)
def forces(
    r, q, v, w, wind, n_seg, sp, diam, mass, jK, jC, att, l0, lk, lc, F, Rw, Tw, jf, jt, bt, aux
):
    """Generalised forces ``F`` (B, 6) of all bodies at one state.

    Parameters
    ----------
    r, q, v, w : arrays (B, 3), (B, 4), (B, 3), (B, 3)
        Positions [m], quaternions, world velocities [m/s], body angular velocities [rad/s].
    wind : array (B, 3)
        Air velocity [m/s] at each body's reference point (zero where masked).
    n_seg : int
        Number of tether segments N.
    sp : array (SP_SIZE,)
        Scalar parameters (see ``SP_*``).
    diam, mass : arrays (N,), (B,)
        Segment diameters [m]; body masses [kg].
    jK, jC : arrays (N, 6)
        Joint stiffness [N/m, N m/rad] and damping [N s/m, N m s/rad], joint frame.
    att, l0, lk, lc : arrays (n_lines, 3), (n_lines,) x 3
        Bridle attachment points (balloon body frame) [m], rest lengths [m], stiffness
        [N/m], damping [N s/m].
    F, Rw, Tw : work/output arrays (B, 6), (B, 3, 3), (B, 3)
    jf, jt : arrays (N, 3)
        Joint force [N] and torque [N m] that the upper body exerts on the lower one, in
        the lower body's frame (ground frame for j0): z component of ``jf`` = tension.
    bt : array (n_lines,)
        Bridle line tensions [N].
    aux : array (AUX_SIZE,)
        Balloon aerodynamic diagnostics.
    """
    B = r.shape[0]
    L = sp[SP_L]
    rho = sp[SP_RHO]
    g = sp[SP_G]
    top = (0.0, 0.0, 0.5 * L)
    bot = (0.0, 0.0, -0.5 * L)
    cdt = sp[SP_CDT]
    cft = sp[SP_CFT]
    dist = (sp[SP_DIST], sp[SP_DIST + 1], sp[SP_DIST + 2])
    kb = sp[SP_KB]
    cbg = sp[SP_CB]
    mu = sp[SP_MU]
    veps = sp[SP_VEPS]
    zero = (0.0, 0.0, 0.0)
    slack = sp[SP_TENSION_ONLY] > 0.0

    # --- the chain, in one pass from the anchor up: at segment j its own loads (weight,
    # buoyancy of displaced air, drag, dead loads, ground) and joint j below it, which
    # completes the wrench on segment j - 1. Body a (below) is carried in registers; the
    # lower body of the anchor joint j0 is the ground (R = I at the origin, at rest).
    # f_own_a: own loads of body a; f_up, t_up: force and world torque on body a from the
    # joint below it.
    Ra, qa, ra, va, wa, sa = IDENTITY, QUAT_IDENTITY, zero, zero, zero, zero
    # Segment 0 and the anchor joint j0 first: the bottom segment may grow or shrink at the
    # anchor (a winch), its ends moving apart at the rate SP_LBOT_RATE, half at each end.
    # Peeled off the loop, so the loop over the other segments has no branch.
    qb = row4(q, 0)
    Rb = quat_matrix(qb)
    set_mat3(Rw, 0, Rb)
    rb = row3(r, 0)
    vb = row3(v, 0)
    wb = rot(Rb, row3(w, 0))
    vr = sub(row3(wind, 0), vb)
    D = diam[0]
    L0 = sp[SP_LBOT]
    half_rate = scale(column(Rb, 2), 0.5 * sp[SP_LBOT_RATE])
    f_own_a = add(
        segment_force(mass[0], D, L0, rho, g, cdt, cft, dist, column(Rb, 2), vr),
        contact_force(D, L0, rb[2], vb, kb, cbg, mu, veps),
    )
    f, t, f_up, _, t_up = joint_wrench(
        Ra,
        qa,
        ra,
        va,
        wa,
        sa,
        Rb,
        qb,
        rb,
        sub(vb, half_rate),
        wb,
        (0.0, 0.0, -0.5 * L0),
        row6(jK, 0),
        row6(jC, 0),
        False,
    )
    set_row3(jf, 0, f)
    set_row3(jt, 0, t)
    Ra, qa, ra, va, wa, sa = Rb, qb, rb, add(vb, half_rate), wb, (0.0, 0.0, 0.5 * L0)
    for j in range(1, n_seg):
        qb = row4(q, j)
        Rb = quat_matrix(qb)
        set_mat3(Rw, j, Rb)
        rb = row3(r, j)
        vb = row3(v, j)
        wb = rot(Rb, row3(w, j))
        vr = sub(row3(wind, j), vb)
        D = diam[j]
        f_own_b = add(
            segment_force(mass[j], D, L, rho, g, cdt, cft, dist, column(Rb, 2), vr),
            contact_force(D, L, rb[2], vb, kb, cbg, mu, veps),
        )
        f, t, f_w, ta_w, tb_w = joint_wrench(
            Ra,
            qa,
            ra,
            va,
            wa,
            sa,
            Rb,
            qb,
            rb,
            vb,
            wb,
            bot,
            row6(jK, j),
            row6(jC, j),
            slack,
        )
        set_row3(jf, j, f)
        set_row3(jt, j, t)
        # segment j - 1 has all its loads
        set_row3(F, j - 1, add(f_own_a, sub(f_w, f_up)))
        set_row3(Tw, j - 1, add(ta_w, t_up))
        Ra, qa, ra, va, wa, sa = Rb, qb, rb, vb, wb, top
        f_own_a = f_own_b
        f_up = f_w
        t_up = tb_w
    s = n_seg - 1
    set_row3(F, s, sub(f_own_a, f_up))
    set_row3(Tw, s, t_up)

    # the top segment (body s) is still Ra, ra, wa; Pc its top end, the confluence point
    Pc = add(ra, rot(Ra, sa))
    if sp[SP_HAS_BALLOON] > 0.0:
        # --- bridle: tension-only elastic lines, confluence point -> hull ring ----------
        nb = n_seg
        qn = row4(q, nb)
        Rn = quat_matrix(qn)
        set_mat3(Rw, nb, Rn)
        rb = row3(r, nb)
        vb = row3(v, nb)
        wb = rot(Rn, row3(w, nb))
        arm_c = sub(Pc, ra)
        vC = add(va, cross(wa, arm_c))
        fs = zero
        ts = zero
        fn = zero
        tn = zero
        for k in range(att.shape[0]):
            arm = rot(Rn, row3(att, k))
            T, u = line_tension(add(rb, arm), add(vb, cross(wb, arm)), Pc, vC, l0[k], lk[k], lc[k])
            bt[k] = T
            fu = scale(u, T)
            fs = add(fs, fu)
            ts = add(ts, cross(arm_c, fu))
            fn = sub(fn, fu)
            tn = sub(tn, cross(arm, fu))
        add_row3(F, s, fs)
        add_row3(Tw, s, ts)

        # --- balloon: weight, buoyancy, aerodynamics (Eq. 15-22) -------------------------
        fn = add(fn, (0.0, 0.0, -mass[nb] * g))
        cb_off = (sp[SP_CB_OFF], sp[SP_CB_OFF + 1], sp[SP_CB_OFF + 2])
        fbuoy, mbuoy = buoyancy(rho, sp[SP_BVOL], g, Rn, cb_off)
        fn = add(fn, fbuoy)
        tn = add(tn, mbuoy)
        vrb = rot_t(Rn, sub(vb, row3(wind, nb)))
        fa, ma, diag = longitudinal_load(
            vrb,
            rho,
            sp[SP_BAREA],
            sp[SP_BLEN],
            sp[SP_ALIM],
            sp[SP_VLIM],
            (sp[SP_AERO], sp[SP_AERO + 1], sp[SP_AERO + 2]),
            (sp[SP_AERO + 3], sp[SP_AERO + 4], sp[SP_AERO + 5]),
            (sp[SP_AERO + 6], sp[SP_AERO + 7], sp[SP_AERO + 8]),
        )
        fn = add(fn, rot(Rn, fa))
        tn = add(tn, rot(Rn, ma))
        aux[AUX_SPEED] = diag[0]
        aux[AUX_ALPHA_DEG] = diag[1]
        aux[AUX_ALPHA_RAW_DEG] = diag[2]
        aux[AUX_CL] = diag[3]
        aux[AUX_CD] = diag[4]
        aux[AUX_CM] = diag[5]
        aux[AUX_OUT_OF_RANGE] = diag[6]
        aux[AUX_BETA_DEG] = 0.0
        if sp[SP_LATERAL] > 0.0:
            fl, ml, beta, beta_oor = lateral_load(
                vrb,
                rho,
                sp[SP_BAREA],
                sp[SP_BLEN],
                sp[SP_ALIM],
                (sp[SP_AERO + 3], sp[SP_AERO + 4], sp[SP_AERO + 5]),
                (sp[SP_AERO + 6], sp[SP_AERO + 7], sp[SP_AERO + 8]),
            )
            fn = add(fn, rot(Rn, fl))
            tn = add(tn, rot(Rn, ml))
            aux[AUX_BETA_DEG] = beta
            if beta_oor > 0.0:
                aux[AUX_OUT_OF_RANGE] = 1.0
        set_row3(F, nb, fn)
        set_row3(Tw, nb, tn)
    else:
        tip = (sp[SP_TIP], sp[SP_TIP + 1], sp[SP_TIP + 2])
        add_row3(F, s, tip)
        add_row3(Tw, s, cross(sub(Pc, ra), tip))

    # torques about each body's reference point, to the body frame
    for b in range(B):
        set_row3(F, b, rot_t(mat3(Rw, b), row3(Tw, b)), 3)


@njit(cache=True, fastmath=CONTRACT)
def joint_loads(r, q, v, w, n_seg, sp, jK, jC, att, l0, lk, lc, jf, jt, bt):
    """The joint forces and torques ``jf``, ``jt`` (N, 3) and the bridle tensions ``bt``
    of :func:`forces` at one state, alone: the same chain pass with the same operations
    in the same order (so the same numbers, to the last bit), without the bodies' own
    loads, the air, the balloon's aerodynamics or the generalised forces, which they do
    not depend on. About a third of :func:`forces`' cost: what the per-step statistics
    of a run need."""
    L = sp[SP_L]
    top = (0.0, 0.0, 0.5 * L)
    bot = (0.0, 0.0, -0.5 * L)
    zero = (0.0, 0.0, 0.0)
    slack = sp[SP_TENSION_ONLY] > 0.0
    Ra, qa, ra, va, wa, sa = IDENTITY, QUAT_IDENTITY, zero, zero, zero, zero
    qb = row4(q, 0)
    Rb = quat_matrix(qb)
    rb = row3(r, 0)
    vb = row3(v, 0)
    wb = rot(Rb, row3(w, 0))
    L0 = sp[SP_LBOT]
    half_rate = scale(column(Rb, 2), 0.5 * sp[SP_LBOT_RATE])
    f, t, _, _, _ = joint_wrench(
        Ra,
        qa,
        ra,
        va,
        wa,
        sa,
        Rb,
        qb,
        rb,
        sub(vb, half_rate),
        wb,
        (0.0, 0.0, -0.5 * L0),
        row6(jK, 0),
        row6(jC, 0),
        False,
    )
    set_row3(jf, 0, f)
    set_row3(jt, 0, t)
    Ra, qa, ra, va, wa, sa = Rb, qb, rb, add(vb, half_rate), wb, (0.0, 0.0, 0.5 * L0)
    for j in range(1, n_seg):
        qb = row4(q, j)
        Rb = quat_matrix(qb)
        rb = row3(r, j)
        vb = row3(v, j)
        wb = rot(Rb, row3(w, j))
        f, t, _, _, _ = joint_wrench(
            Ra, qa, ra, va, wa, sa, Rb, qb, rb, vb, wb, bot, row6(jK, j), row6(jC, j), slack
        )
        set_row3(jf, j, f)
        set_row3(jt, j, t)
        Ra, qa, ra, va, wa, sa = Rb, qb, rb, vb, wb, top
    if sp[SP_HAS_BALLOON] > 0.0:
        Pc = add(ra, rot(Ra, sa))
        nb = n_seg
        Rn = quat_matrix(row4(q, nb))
        rb = row3(r, nb)
        vb = row3(v, nb)
        wb = rot(Rn, row3(w, nb))
        vC = add(va, cross(wa, sub(Pc, ra)))
        for k in range(att.shape[0]):
            arm = rot(Rn, row3(att, k))
            T, _ = line_tension(add(rb, arm), add(vb, cross(wb, arm)), Pc, vC, l0[k], lk[k], lc[k])
            bt[k] = T


@njit(cache=True)
def masked_wind(u, mask, out):
    """``out = u * mask`` row by row (the bodies that feel the wind); False if ``u`` holds a
    NaN or an infinity."""
    for b in range(u.shape[0]):
        for k in range(3):
            x = u[b, k]
            if not math.isfinite(x):
                return False
            out[b, k] = x * mask[b]
    return True


@njit(cache=True)
def advance(V, r_t, q_n, xi_t, gamma, r, q):
    """Positions from velocities: ``r = r_t + gamma v``, ``q = q_n exp(xi_t + gamma w)``."""
    for b in range(V.shape[0]):
        for k in range(3):
            r[b, k] = r_t[b, k] + gamma * V[b, k]
        dq = quat_exp(
            (
                xi_t[b, 0] + gamma * V[b, 3],
                xi_t[b, 1] + gamma * V[b, 4],
                xi_t[b, 2] + gamma * V[b, 5],
            )
        )
        qq = quat_mul(row4(q_n, b), dq)
        n = math.sqrt(qq[0] * qq[0] + qq[1] * qq[1] + qq[2] * qq[2] + qq[3] * qq[3])
        for k in range(4):
            q[b, k] = qq[k] / n


@njit(cache=True, fastmath=CONTRACT)
def residual(
    V,
    r_t,
    q_n,
    xi_t,
    V_t,
    gamma,
    wind,
    n_seg,
    sp,
    diam,
    mass,
    inertia,
    madd,
    jK,
    jC,
    att,
    l0,
    lk,
    lc,
    G,
    r,
    q,
    F,
    Rw,
    Tw,
    jf,
    jt,
    bt,
    aux,
):
    """Residual of one implicit BDF step in velocity form, ``G (B, 6)``.

    .. math:: G_{lin} = (m I + R A R^T)(v - \\tilde v) - \\gamma F_{lin}, \\qquad
              G_{rot} = J (\\omega - \\tilde\\omega) - \\gamma (\\tau - \\omega \\times J\\omega)

    with added mass ``A = diag(madd)`` in the body frame, in the mass matrix at the new
    attitude (never lagged), acting on the ground-relative acceleration as the paper's
    ``F_add = -sigma_b M r''`` does, and ``J`` including the added rotational inertia. There
    is deliberately no Munk moment ``v_b x A v_b``: the steady part of it is inside the
    measured pitch-moment fit for the air-relative flow, and a ground-relative one makes the
    balloon tumble in a wind (MODEL.md). ``r``, ``q`` receive the positions
    (:func:`advance`); :func:`residual_at` is the rest, from given positions.
    """
    advance(V, r_t, q_n, xi_t, gamma, r, q)
    residual_at(
        V,
        V_t,
        gamma,
        wind,
        n_seg,
        sp,
        diam,
        mass,
        inertia,
        madd,
        jK,
        jC,
        att,
        l0,
        lk,
        lc,
        G,
        r,
        q,
        F,
        Rw,
        Tw,
        jf,
        jt,
        bt,
        aux,
    )


@njit(cache=True, fastmath=CONTRACT)
def residual_at(
    V,
    V_t,
    gamma,
    wind,
    n_seg,
    sp,
    diam,
    mass,
    inertia,
    madd,
    jK,
    jC,
    att,
    l0,
    lk,
    lc,
    G,
    r,
    q,
    F,
    Rw,
    Tw,
    jf,
    jt,
    bt,
    aux,
):
    """:func:`residual` from the positions ``r``, ``q`` of ``V``, already computed
    (:func:`advance`): the Newton iteration's first residual is at the predictor, whose
    positions the step's set-up has computed for the wind."""
    forces(
        r,
        q,
        V[:, 0:3],
        V[:, 3:6],
        wind,
        n_seg,
        sp,
        diam,
        mass,
        jK,
        jC,
        att,
        l0,
        lk,
        lc,
        F,
        Rw,
        Tw,
        jf,
        jt,
        bt,
        aux,
    )
    for b in range(V.shape[0]):
        R = mat3(Rw, b)
        J = mat3(inertia, b)
        dv = (V[b, 0] - V_t[b, 0], V[b, 1] - V_t[b, 1], V[b, 2] - V_t[b, 2])
        a = rot_t(R, dv)
        ma = rot(R, (madd[b, 0] * a[0], madd[b, 1] * a[1], madd[b, 2] * a[2]))
        for k in range(3):
            G[b, k] = mass[b] * dv[k] + ma[k] - gamma * F[b, k]
        om = (V[b, 3], V[b, 4], V[b, 5])
        gyro = cross(om, rot(J, om))
        Jdw = rot(J, sub(om, (V_t[b, 3], V_t[b, 4], V_t[b, 5])))
        for k in range(3):
            G[b, 3 + k] = Jdw[k] - gamma * (F[b, 3 + k] - gyro[k])


@njit(cache=True)
def jacobian_blocks(
    V,
    r_t,
    q_n,
    xi_t,
    V_t,
    gamma,
    wind,
    n_seg,
    sp,
    diam,
    mass,
    inertia,
    madd,
    jK,
    jC,
    att,
    l0,
    lk,
    lc,
    G0,
    lo,
    dg,
    up,
    eps_scale,
    G,
    r,
    q,
    F,
    Rw,
    Tw,
    jf,
    jt,
    bt,
    aux,
):
    """Finite-difference Newton matrix ``dG/dV`` as three block diagonals (B, 6, 6).

    ``G0`` is the residual at ``V``. Bodies are coloured by index mod 3: perturbing one
    DOF of every third body at once leaves their row blocks (b-1, b, b+1) disjoint, so 18
    residual evaluations give the whole block-tridiagonal matrix: ``dg[b] = dG_b/dV_b``,
    ``lo[b] = dG_b/dV_{b-1}``, ``up[b] = dG_b/dV_{b+1}`` (:mod:`.blocktri`'s layout).
    """
    B = V.shape[0]
    Vp = V.copy()
    for color in range(3):
        for d in range(NDOF):
            for b in range(color, B, 3):
                h = eps_scale * (1.0 + abs(V[b, d]))
                Vp[b, d] = V[b, d] + h
            residual(
                Vp,
                r_t,
                q_n,
                xi_t,
                V_t,
                gamma,
                wind,
                n_seg,
                sp,
                diam,
                mass,
                inertia,
                madd,
                jK,
                jC,
                att,
                l0,
                lk,
                lc,
                G,
                r,
                q,
                F,
                Rw,
                Tw,
                jf,
                jt,
                bt,
                aux,
            )
            for b in range(color, B, 3):
                h = Vp[b, d] - V[b, d]
                for k in range(NDOF):
                    dg[b, k, d] = (G[b, k] - G0[b, k]) / h
                    if b > 0:
                        up[b - 1, k, d] = (G[b - 1, k] - G0[b - 1, k]) / h
                    if b < B - 1:
                        lo[b + 1, k, d] = (G[b + 1, k] - G0[b + 1, k]) / h
                Vp[b, d] = V[b, d]


@njit(cache=True)
def potential_energy(r, q, n_seg, sp, diam, mass, jK, att, l0, lk):
    """Potential energy [J]: gravity net of air buoyancy, bushings, bridle, ground.

    The sum of the potentials of the conservative parts of :func:`forces`, law by law.
    """
    L = sp[SP_L]
    rho = sp[SP_RHO]
    g = sp[SP_G]
    top = (0.0, 0.0, 0.5 * L)
    bot = (0.0, 0.0, -0.5 * L)
    dist = (sp[SP_DIST], sp[SP_DIST + 1], sp[SP_DIST + 2])
    E = 0.0
    for i in range(n_seg):
        ri = row3(r, i)
        Li = sp[SP_LBOT] if i == 0 else L
        E += segment_potential(mass[i], diam[i], Li, rho, g, dist, ri)
        E += contact_potential(diam[i], Li, r[i, 2], sp[SP_KB])
    zero = (0.0, 0.0, 0.0)
    Ra, qa, ra, sa = IDENTITY, QUAT_IDENTITY, zero, zero  # the ground below j0
    for j in range(n_seg):
        qb = row4(q, j)
        Rb = quat_matrix(qb)
        rb = row3(r, j)
        if j == 0:
            bot_j = (0.0, 0.0, -0.5 * sp[SP_LBOT])
            top_j = (0.0, 0.0, 0.5 * sp[SP_LBOT])
        else:
            bot_j = bot
            top_j = top
        d, phi, _ = joint_deflection(Ra, qa, ra, sa, Rb, qb, rb, bot_j)
        E += joint_potential(d, phi, row6(jK, j), sp[SP_TENSION_ONLY] > 0.0 and j > 0)
        Ra, qa, ra, sa = Rb, qb, rb, top_j
    Pc = add(ra, rot(Ra, sa))
    if sp[SP_HAS_BALLOON] > 0.0:
        nb = n_seg
        rb = row3(r, nb)
        Rn = quat_matrix(row4(q, nb))
        E += mass[nb] * g * r[nb, 2]
        cb_off = (sp[SP_CB_OFF], sp[SP_CB_OFF + 1], sp[SP_CB_OFF + 2])
        E += buoyancy_potential(rho, sp[SP_BVOL], g, rb, Rn, cb_off)
        for k in range(att.shape[0]):
            E += line_potential(add(rb, rot(Rn, row3(att, k))), Pc, l0[k], lk[k])
    else:
        E -= sp[SP_TIP] * Pc[0] + sp[SP_TIP + 1] * Pc[1] + sp[SP_TIP + 2] * Pc[2]
    return E
