"""Reference explicit equations of motion for the examples of Udwadia & Bulatovic,
"On the Equations of Motion for Constrained Systems and Their Stability".

How this file was obtained
--------------------------
Independently of the cdyn engine (nothing under ``engine/`` or ``cli/`` was read or imported).
For every example:

1. the unconstrained system (M = I, force Q) and the constraints were written down as the
   paper states them (they are kept, as sympy expressions, in ``SYSTEMS`` below);
2. the explicit acceleration was derived from the paper's Eq. (5),
   ``q'' = a + A^T (A A^T)^+ (b - A a)`` with ``a = Q`` (M = I), where ``A q'' = b`` comes from
   differentiating each holonomic constraint phi twice and each nonholonomic psi once;
3. the printed explicit equation was transcribed literally (``PRINTED``);
4. the two were compared with ``simplify(lhs - rhs)``. Where they differ, the paper's other
   results (equilibria, characteristic equations, solutions, initial conditions, later
   specialisations) decided whether the stated system or the printed formula is wrong.
   The findings are in ``specs/paper/ERRATA.md``.

``PAPER_EQUATIONS[key]["q_ddot"]`` is the CORRECT acceleration, written in the paper's printed
shape with the errata fixed. ``printed_matches`` says whether the literal transcription equals it
(``None`` for Ex 6B/6C/6D, which have no printed equation). ``substitutions`` must be applied
before comparing (Ex 3 exponents). Modelling choices:

* ex05 (Eq. 86) is taken with general ``f = Function('f')`` but with the quadratic potential the
  paper uses afterwards, V = (a_x x^2 + a_y y^2 + a_z z^2)/2, and linear damping delta_*.
  ``substitute_f(expr, sp.sin(z))`` specialises it (with delta_* = 0 it gives ex05_sin).
* ex10b uses the system as STATED (corrected Eq. (167), i.e. y'' = -x - y', and
  psi = y' - z x' - z'^2); the printed Eq. (171) belongs to a different system
  (see ``ALTERNATIVE_READINGS``).
* ex11 is the Ex 11 system (Eq. 99 + constraint 100), whose equation is Eq. (101) (= ex07);
  ex11_holonomic adds phi = 15y + 8z (Eq. 175); its q'' is Eq. (5) off the constraint manifold.
* ex12 uses -c3*x3_dot in the third row of Eq. (184).

Run ``python tests/reference/paper_equations.py`` to re-derive every entry from Eq. (5) and
check it (and the ``printed_matches`` flags) symbolically.
"""

import sympy as sp

_R = {"real": True}

t = sp.Symbol("t", **_R)

# coordinates
x1, x2, x3 = sp.symbols("x1 x2 x3", **_R)
x, y, z = sp.symbols("x y z", **_R)
# velocities
x1_dot, x2_dot, x3_dot = sp.symbols("x1_dot x2_dot x3_dot", **_R)
x_dot, y_dot, z_dot = sp.symbols("x_dot y_dot z_dot", **_R)
# parameters
k1, k2, k3, g = sp.symbols("k1 k2 k3 g", **_R)
p, s, r = sp.symbols("p s r", **_R)
alpha = sp.Symbol("alpha", **_R)
a_x, a_y, a_z, b_x, b_z = sp.symbols("a_x a_y a_z b_x b_z", **_R)
delta_x, delta_y, delta_z = sp.symbols("delta_x delta_y delta_z", **_R)
c1, c2, c3 = sp.symbols("c1 c2 c3", **_R)

f = sp.Function("f")  # Ex 5 / Ex 9C: arbitrary C^2 function f(z)
_F = f(z)
_Fp = sp.diff(f(z), z)

_sin, _cos, _R_ = sp.sin, sp.cos, sp.Rational

VELOCITY = {
    x1: x1_dot, x2: x2_dot, x3: x3_dot,
    x: x_dot, y: y_dot, z: z_dot,
}

# ---------------------------------------------------------------------------------------------
# The systems as (corrected and) stated: unconstrained force Q (M = I) and constraints.
# ---------------------------------------------------------------------------------------------
_Q11 = [-k1 * x1, -k2 * x2]
_Q6 = [-alpha * y, alpha * x, -1]                          # Eq. (92)
_Q7 = [-7 * x - 14 * y - 8 * z, x, y]                      # Eq. (99), matrix times [x, y, z]
_Q10 = [y - x_dot, -x - y_dot, -1 - z_dot]                 # Eq. (167), corrected: y'' = -x - y'
_Q5 = [-(a_x * x + delta_x * x_dot), -(a_y * y + delta_y * y_dot), -(a_z * z + delta_z * z_dot)]
_Q9C = [-(a_x * x + b_x * x**3 + delta_x * x_dot), -(a_y * y + delta_y * y_dot),
        -(a_z * z + b_z * z**3 + delta_z * z_dot)]
_Q12 = [-k1 * x1 - c1 * x1_dot + x1**3, -k2 * x2 - c2 * x2_dot + x1 * x3,
        -k3 * x3 - c3 * x3_dot + x3**3]                     # Eq. (184), corrected third row

_PHI3 = x1**p / p + x1 - x2**s / s - x2**r / r             # Eq. (43)


def _sys(coords, forces, holonomic=(), nonholonomic=()):
    return {"coordinates": coords, "forces": forces,
            "holonomic": list(holonomic), "nonholonomic": list(nonholonomic)}


SYSTEMS = {
    "ex01": _sys([x1, x2], _Q11, [x1 - x2**2 / 2 - g * _sin(t)]),
    "ex02": _sys([x1, x2], _Q11, [x1**2 + x1 - x2**2 / 2 - x2 - g * _sin(t)]),
    "ex03_odd": _sys([x1, x2], _Q11, [_PHI3]),
    "ex03_even": _sys([x1, x2], _Q11, [_PHI3]),
    "ex04a": _sys([x, y, z], [0, 0, 0], [], [x_dot * z - y_dot]),
    "ex04b": _sys([x1, x2, x3], [0, 0, 0], [], [(2 * x1 + x3**2) * x1_dot - x2_dot]),
    "ex05": _sys([x, y, z], _Q5, [], [y_dot - alpha * _F * x_dot]),
    "ex05_sin": _sys([x, y, z], [-a_x * x, -a_y * y, -a_z * z], [],
                     [y_dot - alpha * _sin(z) * x_dot]),
    "ex06a": _sys([x, y, z], _Q6, [], [y_dot - z * x_dot - z_dot]),
    "ex06b": _sys([x, y, z], _Q6, [z - x**2], [y_dot - z * x_dot - z_dot]),
    "ex06c": _sys([x, y, z], _Q6, [], [y_dot - y * x_dot - z_dot, y * x_dot - z_dot]),
    "ex06d": _sys([x, y, z], _Q6, [],
                  [x_dot - y_dot * z_dot - x_dot * z_dot, y_dot + y_dot * z_dot + x_dot * z_dot]),
    "ex07": _sys([x, y, z], _Q7, [], [x_dot - y * z_dot]),
    "ex08a": _sys([x1, x2], _Q11, [x1 - x2**2 / 2]),
    "ex08b": _sys([x1, x2, x3], [-k1 * x1, -k2 * x2, -k3 * x3], [x1 - (x2**2 + x3**2) / 2]),
    "ex09a": _sys([x, y, z], [0, 1, 0], [], [y_dot - (x**2 + y**2 + z**2) * x_dot]),
    "ex09b": _sys([x, y, z], _Q5, [], [y_dot - z * x_dot]),
    "ex09c": _sys([x, y, z], _Q9C, [], [y_dot - alpha * _F * x_dot]),
    "ex10a": _sys([x, y, z], _Q10, [], [y_dot - z * x_dot - z_dot]),
    "ex10b": _sys([x, y, z], _Q10, [], [y_dot - z * x_dot - z_dot**2]),
    "ex11": _sys([x, y, z], _Q7, [], [x_dot - y * z_dot]),
    "ex11_holonomic": _sys([x, y, z], _Q7, [15 * y + 8 * z], [x_dot - y * z_dot]),
    "ex12": _sys([x1, x2, x3], _Q12, [], [x2_dot - (x3_dot**2 - x1_dot**2) / 2]),
}

# ---------------------------------------------------------------------------------------------
# Correct explicit accelerations, in the paper's printed shape.
# ---------------------------------------------------------------------------------------------
# Ex 1, Eq. (18)
_W1 = x2_dot**2 - g * _sin(t) + k1 * x1 - k2 * x2**2
_ex01 = [-k1 * x1 + _W1 / (1 + x2**2), -k2 * x2 - x2 * _W1 / (1 + x2**2)]

# Ex 2, Eq. (35)
_D2 = (2 * x1 + 1) ** 2 + (x2 + 1) ** 2
_W2 = (x2_dot**2 - 2 * x1_dot**2 - g * _sin(t) + 2 * k1 * x1**2 - k2 * x2**2 + k1 * x1
       - k2 * x2)
_ex02 = [-k1 * x1 + (2 * x1 + 1) * _W2 / _D2, -k2 * x2 - (x2 + 1) * _W2 / _D2]

# Ex 3, Eq. (45), alpha_3 := x1^(p-1) + 1, beta_3 := x2^(s-1) + x2^(r-1), A = [alpha_3, -beta_3]
_al3 = x1 ** (p - 1) + 1
_be3 = x2 ** (s - 1) + x2 ** (r - 1)
_W3 = (((s - 1) * x2 ** (s - 2) + (r - 1) * x2 ** (r - 2)) * x2_dot**2
       - (p - 1) * x1 ** (p - 2) * x1_dot**2 + _al3 * k1 * x1 - _be3 * k2 * x2)
_ex03 = [-k1 * x1 + _al3 * _W3 / (_al3**2 + _be3**2), -k2 * x2 - _be3 * _W3 / (_al3**2 + _be3**2)]

# Ex 4A, Eq. (57) (corrected: factor z in x'')
_ex04a = [-z * x_dot * z_dot / (1 + z**2), x_dot * z_dot / (1 + z**2), sp.Integer(0)]

# Ex 4B, Eq. (82)
_D4 = 1 + (2 * x1 + x3**2) ** 2
_ex04b = [-2 / _D4 * (2 * x1 + x3**2) * (x1_dot + x3 * x3_dot) * x1_dot,
          2 / _D4 * (x1_dot + x3 * x3_dot) * x1_dot, sp.Integer(0)]

# Ex 5, Eq. (86) (corrected: f(z) where f'(z) is printed, except in the x'z' terms),
# with V = (a_x x^2 + a_y y^2 + a_z z^2)/2 and damping
_Vbx = a_x * x + delta_x * x_dot
_Vby = a_y * y + delta_y * y_dot
_Vbz = a_z * z + delta_z * z_dot
_D5 = 1 + alpha**2 * _F**2
_ex05 = [-(_Vbx + alpha * _F * _Vby + alpha**2 * _F * _Fp * x_dot * z_dot) / _D5,
         -alpha * (_Vbx * _F + alpha * _F**2 * _Vby - _Fp * x_dot * z_dot) / _D5,
         -_Vbz]

# Ex 5 with f = sin, no damping, Eq. (91) (corrected: alpha in the a_y term of y'')
_D5s = 1 + alpha**2 * _sin(z) ** 2
_ex05_sin = [
    -(a_x * x + alpha * _sin(z) * (alpha * _cos(z) * x_dot * z_dot + a_y * y)) / _D5s,
    -alpha * (a_x * x * _sin(z) + alpha * a_y * y * _sin(z) ** 2 - _cos(z) * x_dot * z_dot) / _D5s,
    -a_z * z,
]

# Ex 6A, Eq. (94)
_D6 = 2 + z**2
_ex06a = [(z - 2 * alpha * y + alpha * x * z - z * x_dot * z_dot) / _D6,
          (alpha * x - 1 + alpha * x * z**2 - alpha * y * z + x_dot * z_dot) / _D6,
          (alpha * x - 1 + alpha * y * z - z**2 - x_dot * z_dot) / _D6]

# Ex 6B (no printed equation): phi = z - x^2, psi = y' - z x' - z';  det(A A^T) = _D6b
_D6b = 1 + 8 * x**2 + 4 * x * z + z**2
_ex06b = [
    (alpha * (2 * x**2 + x * z - y) - 2 * x - 8 * x * x_dot**2 - 2 * x * x_dot * z_dot
     - 2 * z * x_dot**2 - z * x_dot * z_dot) / _D6b,
    (alpha * (4 * x**3 + 4 * x**2 * z - 2 * x * y + x * z**2 - y * z) - 4 * x**2 - 2 * x * z
     + 2 * x_dot**2 - 4 * x * z * x_dot**2 + x_dot * z_dot + 4 * x**2 * x_dot * z_dot) / _D6b,
    2 * (alpha * (2 * x**3 + x**2 * z - x * y) - 2 * x**2 + x_dot**2 * (1 + 2 * x * z + z**2)
         - x_dot * z_dot * (2 * x**2 + x * z)) / _D6b,
]

# Ex 6C (no printed equation): psi1 = y' - y x' - z', psi2 = y x' - z'
_N6c = alpha * y**2 * (2 * x - 1) - y**2 + x_dot * y_dot
_ex06c = [y * (alpha * (2 * x - 1) - 1 - 5 * x_dot * y_dot) / (1 + 5 * y**2),
          2 * _N6c / (1 + 5 * y**2),
          _N6c / (1 + 5 * y**2)]

# Ex 6D (no printed equation): psi1 = x' - y'z' - x'z', psi2 = y' + y'z' + x'z'.
# A = [[1 - z', -z', -(x'+y')], [z', 1 + z', x'+y']], det(A A^T) = 1 + 2 (x'+y')^2 > 0:
# full rank 2 everywhere.
_s6 = x_dot + y_dot
_N6d = 1 + alpha * (x + y) * _s6
_ex06d = [-_s6 * _N6d / (1 + 2 * _s6**2), _s6 * _N6d / (1 + 2 * _s6**2), -_N6d / (1 + 2 * _s6**2)]

# Ex 7 / Ex 11, Eq. (101) (corrected: y' z' instead of y z' in x'')
_D7 = 1 + y**2
_ex07 = [(y**2 - 14 * y**3 - 7 * x * y**2 - 8 * y**2 * z + y_dot * z_dot) / _D7,
         x,
         (y - 14 * y**2 - 7 * x * y - 8 * y * z - y * y_dot * z_dot) / _D7]

# Ex 8A (g = 0): x1'' from Eq. (18) with g = 0; x2'' is Eq. (129) corrected (x2 x2'^2, not x2'^3)
_ex08a = [-k1 * x1 + (x2_dot**2 + k1 * x1 - k2 * x2**2) / (1 + x2**2),
          -(k2 * x2 + x2 * x2_dot**2 + k1 * x1 * x2) / (1 + x2**2)]

# Ex 8B, Eq. (132)
_D8 = 1 + x2**2 + x3**2
_g8 = x2_dot**2 + x3_dot**2 + k1 * x1 - k2 * x2**2 - k3 * x3**2
_ex08b = [-k1 * x1 + _g8 / _D8, -k2 * x2 - x2 * _g8 / _D8, -k3 * x3 - x3 * _g8 / _D8]

# Ex 9A, Eq. (150)
_S9 = x**2 + y**2 + z**2
_P9 = x * x_dot + y * y_dot + z * z_dot
_ex09a = [_S9 * (1 - 2 * x_dot * _P9) / (1 + _S9**2),
          (_S9**2 + 2 * x_dot * _P9) / (1 + _S9**2), sp.Integer(0)]

# Ex 9B, Eq. (153)
_ex09b = [
    -(a_x * x + a_y * y * z + z * x_dot * z_dot + delta_x * x_dot + delta_y * z * y_dot)
    / (1 + z**2),
    (x_dot * z_dot - a_x * x * z - a_y * y * z**2 - delta_x * z * x_dot - delta_y * z**2 * y_dot)
    / (1 + z**2),
    -a_z * z - delta_z * z_dot,
]

# Ex 9C, Eq. (155)
_G9 = a_x * x + b_x * x**3 + delta_x * x_dot + alpha * a_y * _F * y + alpha * delta_y * _F * y_dot
_ex09c = [-(_G9 + alpha**2 * _F * _Fp * x_dot * z_dot) / _D5,
          -(alpha * _F * _G9 - alpha * _Fp * x_dot * z_dot) / _D5,
          -(a_z * z + b_z * z**3 + delta_z * z_dot)]

# Ex 10A, Eq. (168) (correct for the corrected Eq. (167): y'' = -x - y')
_D10 = z**2 + 2
_ex10a = [(2 * y + z - x * z - 2 * x_dot - z * y_dot + z * z_dot - z * x_dot * z_dot) / _D10,
          (-1 - x + y * z - x * z**2 - (1 + z**2) * y_dot - z_dot - z * x_dot + x_dot * z_dot)
          / _D10,
          (-1 - x - z**2 - y * z - y_dot - (1 + z**2) * z_dot + z * x_dot - x_dot * z_dot) / _D10]

# Ex 10B, Eq. (171) re-derived for the stated system (corrected (167), psi = y' - z x' - z'^2)
_D10b = 1 + z**2 + 4 * z_dot**2
_ex10b = [
    (y - x * z - x_dot + 2 * z_dot**2 * (2 * y + z - 2 * x_dot)
     - z * (y_dot - 2 * z_dot + x_dot * z_dot)) / _D10b,
    -(z * (x_dot - y) + z**2 * (y_dot + x) + z_dot * (2 - x_dot)
      + 2 * z_dot**2 * (1 + 2 * y_dot + 2 * x)) / _D10b,
    -(1 + z**2 + z_dot * (1 + 2 * x + z**2 + 2 * y * z - 2 * x_dot * z + 2 * x_dot * z_dot
                          + 2 * y_dot)) / _D10b,
]

# Ex 11 with phi = 15 y + 8 z, Eq. (175) (Eq. (5) form; on the manifold 15y'+8z'=0 the last
# terms equal -(289/8) y'^2 and -(225/8) y y'^2, which is what the paper prints, OCR-garbled)
_D11 = 289 + 225 * y**2
_K11 = 7 * x + 14 * y + 8 * z
_ex11h = [
    15 / _D11 * (-15 * y**2 * _K11 - 8 * x * y + 15 * y**2 + _R_(289, 15) * y_dot * z_dot),
    8 / _D11 * (8 * x + 15 * y * _K11 - 15 * y + 15 * y * y_dot * z_dot),
    -15 / _D11 * (8 * x + 15 * y * _K11 - 15 * y + 15 * y * y_dot * z_dot),
]

# Ex 12, Eq. (C1)-(C4) (corrected OCR; -c3*x3_dot in Eq. (184))
_D12 = 1 + x1_dot**2 + x3_dot**2
_F1 = (-(k1 * x1 + c1 * x1_dot) * (1 + x3_dot**2) + x1_dot * (k2 * x2 - k3 * x3 * x3_dot)
       + x1_dot * (c2 * x2_dot - c3 * x3_dot**2) + x1**3 * (1 + x3_dot**2)
       + x3 * x1_dot * (x3**2 * x3_dot - x1))
_F2 = (k1 * x1 * x1_dot - k2 * x2 * (x1_dot**2 + x3_dot**2) - k3 * x3 * x3_dot
       + c1 * x1_dot**2 - c2 * x2_dot * (x1_dot**2 + x3_dot**2) - c3 * x3_dot**2
       + x1 * x3 * (x1_dot**2 + x3_dot**2) - x1**3 * x1_dot + x3**3 * x3_dot)
_F3 = (-x3_dot * (k2 * x2 + k1 * x1 * x1_dot) - (k3 * x3 + c3 * x3_dot) * (1 + x1_dot**2)
       - x3_dot * (c2 * x2_dot + c1 * x1_dot**2) + x3**3 * (1 + x1_dot**2)
       + x1 * x3_dot * (x1**2 * x1_dot + x3))
_ex12 = [_F1 / _D12, _F2 / _D12, _F3 / _D12]


def _entry(eq, coords, qdd, matches, erratum, subs=None):
    return {"equation": eq, "coordinates": [str(c) for c in coords], "q_ddot": qdd,
            "substitutions": dict(subs or {}), "printed_matches": matches, "erratum": erratum}


PAPER_EQUATIONS: dict[str, dict] = {
    "ex01": _entry("Eq. (18)", [x1, x2], _ex01, True, None),
    "ex02": _entry("Eq. (35)", [x1, x2], _ex02, True, None),
    "ex03_odd": _entry(
        "Eq. (45)", [x1, x2], _ex03, True,
        "Eq. (45) is correct (ignore the stray 'b'); the text before it calls the matrix "
        "A = [alpha, beta] although A = [alpha, -beta], which is what its A^+ is for.",
        {p: 7, s: 6, r: 8}),
    "ex03_even": _entry(
        "Eq. (45)", [x1, x2], _ex03, True,
        "Eq. (45) is correct (ignore the stray 'b'); the text before it calls the matrix "
        "A = [alpha, beta] although A = [alpha, -beta], which is what its A^+ is for.",
        {p: 8, s: 6, r: 10}),
    "ex04a": _entry(
        "Eq. (57)", [x, y, z], _ex04a, False,
        "Printed x'' = -x'z'/(1+z^2) lacks the factor z: x'' = -z x'z'/(1+z^2); it follows from "
        "Eq. (5), from solution (58) and from the right side z x'z' of Eq. (79)."),
    "ex04b": _entry("Eq. (82)", [x1, x2, x3], _ex04b, True, None),
    "ex05": _entry(
        "Eq. (86)", [x, y, z], _ex05, False,
        "For psi = y' - alpha f(z) x' the row is A = [-alpha f(z), 1, 0], not "
        "[-alpha f'(z), 1, 0]; Eq. (86) must read f(z) wherever it prints f'(z) except in "
        "the x'z' terms (x row: alpha^2 f f' x'z'; y row: f' x'z'), and y'(0) = alpha p f(c). "
        "Shown here with V = (a_x x^2 + a_y y^2 + a_z z^2)/2 and damping."),
    "ex05_sin": _entry(
        "Eq. (91)", [x, y, z], _ex05_sin, False,
        "The y'' row lacks a factor alpha: -alpha[a_x x sin z + alpha a_y y sin^2 z - cos z x'z']"
        "/Delta ('a cos(z)' in the x row is alpha cos z); y'(0) = alpha p sin(c), not 'apc'."),
    "ex06a": _entry("Eq. (94)", [x, y, z], _ex06a, True, None),
    "ex06b": _entry(
        "Ex 6B (no printed equation)", [x, y, z], _ex06b, None,
        "No explicit equation is printed; derived from Eq. (5). A (2x3) has full rank "
        "everywhere."),
    "ex06c": _entry(
        "Ex 6C (no printed equation)", [x, y, z], _ex06c, None,
        "No explicit equation is printed; derived from Eq. (5). A (2x3) has full rank "
        "everywhere."),
    "ex06d": _entry(
        "Ex 6D (no printed equation)", [x, y, z], _ex06d, None,
        "No explicit equation is printed; derived from Eq. (5). A has full rank 2 everywhere "
        "(det(A A^T) = 1 + 2(x'+y')^2); on the constraint set x' = y' = 0: x'' = y'' = 0, "
        "z'' = -1."),
    "ex07": _entry(
        "Eq. (101)", [x, y, z], _ex07, False,
        "In x'' the term y z' must be y' z' (b = y'z'). Eq. (99)'s matrix multiplies the "
        "positions [x, y, z] (the stiffness matrix), not the velocities."),
    "ex08a": _entry(
        "Eq. (129)", [x1, x2], _ex08a, False,
        "Eq. (129) prints x2'^3 in the x2 row: it must be x2 x2'^2, i.e. "
        "x2'' = -(k2 x2 + x2 x2'^2 + k1 x1 x2)/(1 + x2^2) (Eq. (18) with g = 0, Eq. (127)). "
        "x1'' is Eq. (18) with g = 0."),
    "ex08b": _entry(
        "Eq. (132)", [x1, x2, x3], _ex08b, True,
        "Eq. (132) is correct; the reduced Eq. (133) derived from it has typos (see ERRATA.md)."),
    "ex09a": _entry("Eq. (150)", [x, y, z], _ex09a, True, None),
    "ex09b": _entry("Eq. (153)", [x, y, z], _ex09b, True, None),
    "ex09c": _entry("Eq. (155)", [x, y, z], _ex09c, True, None),
    "ex10a": _entry(
        "Eq. (168)", [x, y, z], _ex10a, True,
        "Eq. (168) is correct for y'' = -x - y'; Eq. (167) misprints it as y'' = x - y' "
        "(equilibria x = -1, y = -z and Eq. (169) also need -x)."),
    "ex10b": _entry(
        "Eq. (171)", [x, y, z], _ex10b, False,
        "Eq. (171) is exactly Eq. (5) for y'' = +x - y' and psi = y' - z x' - z'^2/2 "
        "(Delta = 1 + z^2 + z'^2); for the stated system (corrected (167), psi = y' - z x' - z'^2) "
        "Delta = 1 + z^2 + 4 z'^2. 'No equilibria' holds for both."),
    "ex11": _entry(
        "Eq. (101)", [x, y, z], _ex07, False,
        "Same as ex07: in x'' the term y z' must be y' z'; Eq. (99) multiplies [x, y, z]."),
    "ex11_holonomic": _entry(
        "Eq. (175)", [x, y, z], _ex11h, False,
        "The printed -(289/8)y^2 and -(225/8)y^2 are -(289/8)y'^2 and -(225/8)y y'^2, got by "
        "substituting z' = -15y'/8, so they hold only on the manifold; Eq. (5) off it gives "
        "+(289/15)y'z' and +15 y y'z'."),
    "ex12": _entry(
        "Eq. (C1)", [x1, x2, x3], _ex12, False,
        "Eq. (184) row 3 must be -k3 x3 - c3 x3' + x3^3 (not -c3 x1'), as Eqs. (187), (188) "
        "show. The OCR of (C2)-(C4) dots x1^3, x3^3, x1^2, x3^2; with those fixed C1 is right."),
}

# ---------------------------------------------------------------------------------------------
# Literal transcriptions of the printed equations (None = row not printed).
# ---------------------------------------------------------------------------------------------
_Dp5 = 1 + alpha**2 * _Fp**2
_Gp9 = _G9
PRINTED = {
    "ex01": _ex01, "ex02": _ex02, "ex03_odd": _ex03, "ex03_even": _ex03,
    "ex04a": [-x_dot * z_dot / (1 + z**2), x_dot * z_dot / (1 + z**2), 0],
    "ex04b": _ex04b,
    "ex05": [-(_Vbx + alpha * _Fp * _Vby + alpha**2 * _Fp * _Fp * x_dot * z_dot) / _Dp5,
             -alpha * (_Vbx * _Fp + alpha * _Fp**2 * _Vby - _Fp * x_dot * z_dot) / _Dp5,
             -_Vbz * _Dp5 / _Dp5],
    # 'a cos(z)' read as alpha cos(z)
    "ex05_sin": [_ex05_sin[0],
                 -alpha * (a_x * x * _sin(z) + a_y * y * _sin(z) ** 2 - _cos(z) * x_dot * z_dot)
                 / _D5s,
                 -a_z * z],
    "ex06a": _ex06a,
    "ex07": [(y**2 - 14 * y**3 - 7 * x * y**2 - 8 * y**2 * z + y * z_dot) / _D7, x, _ex07[2]],
    "ex08a": [None, -(k2 * x2 + x2_dot**3 + k1 * x1 * x2) / (1 + x2**2)],
    "ex08b": _ex08b, "ex09a": _ex09a, "ex09b": _ex09b,
    "ex09c": [-(_Gp9 + alpha**2 * _F * _Fp * x_dot * z_dot) / _D5,
              -(alpha * _F * (a_x * x + b_x * x**3 + delta_x * x_dot + alpha * a_y * _F * y
                              + alpha * delta_y * _F * y_dot) - alpha * _Fp * x_dot * z_dot) / _D5,
              -(a_z * z + b_z * z**3 + delta_z * z_dot)],
    "ex10a": _ex10a,
    "ex10b": [
        (y + x * z - x_dot + z_dot**2 * (y + z - x_dot) - z * (y_dot - z_dot + x_dot * z_dot))
        / (1 + z**2 + z_dot**2),
        -(z * (x_dot - y) + z**2 * (y_dot - x) + z_dot * (1 - x_dot) + z_dot**2 * (1 + y_dot - x))
        / (1 + z**2 + z_dot**2),
        -(1 + z**2 + z_dot * (1 - x + z**2 + y * z - x_dot * z + x_dot * z_dot + y_dot))
        / (1 + z**2 + z_dot**2),
    ],
    "ex11": [(y**2 - 14 * y**3 - 7 * x * y**2 - 8 * y**2 * z + y * z_dot) / _D7, x, _ex07[2]],
    "ex11_holonomic": [
        15 / _D11 * (-15 * y**2 * _K11 - 8 * x * y + 15 * y**2 - _R_(289, 8) * y**2),
        8 / _D11 * (8 * x + 15 * y * _K11 - 15 * y - _R_(225, 8) * y**2),
        -15 / _D11 * (8 * x + 15 * y * _K11 - 15 * y - _R_(225, 8) * y**2),
    ],
    "ex12": [
        (-(k1 * x1 + c1 * x1_dot) * (1 + x3_dot**2) + x1_dot * (k2 * x2 - k3 * x3 * x3_dot)
         + x1_dot * (c2 * x2_dot - c3 * x3_dot**2) + x1_dot**3 * (1 + x3_dot**2)
         + x3 * x1_dot * (x3_dot**2 * x3_dot - x1)) / _D12,
        (k1 * x1 * x1_dot - k2 * x2 * (x1_dot**2 + x3_dot**2) - k3 * x3 * x3_dot
         + c1 * x1_dot**2 - c2 * x2_dot * (x1_dot**2 + x3_dot**2) - c3 * x3_dot**2
         + x1 * x3 * (x1_dot**2 + x3_dot**2) - x1_dot**3 * x1_dot + x3_dot**3 * x3_dot) / _D12,
        (-x3_dot * (k2 * x2 + k1 * x1 * x1_dot) - (k3 * x3 + c3 * x3_dot) * (1 + x1_dot**2)
         - x3_dot * (c2 * x2_dot + c1 * x1_dot**2) + x3_dot**3 * (1 + x1_dot**2)
         + x1 * x3_dot * (x1_dot**2 * x1_dot + x3)) / _D12,
    ],
}

# ---------------------------------------------------------------------------------------------
# Other readings that reproduce a printed formula exactly (for the record; not the reference).
# ---------------------------------------------------------------------------------------------
ALTERNATIVE_READINGS = {
    # Eq. (171) as printed is Eq. (5) for this system:
    "ex10b_as_printed": {
        "system": _sys([x, y, z], [y - x_dot, x - y_dot, -1 - z_dot], [],
                       [y_dot - z * x_dot - z_dot**2 / 2]),
        "q_ddot": PRINTED["ex10b"],
    },
}


def substitute_f(expr, fz):
    """Replace the arbitrary f(z) of ex05 / ex09c by a concrete expression in z, e.g.
    ``substitute_f(e, sp.sin(z))`` (f'(z) becomes cos(z))."""
    return sp.sympify(expr).subs(f(z), fz).doit()


# ---------------------------------------------------------------------------------------------
# Self-check: re-derive everything from Eq. (5).
# ---------------------------------------------------------------------------------------------
def explicit_acceleration(coords, forces, holonomic=(), nonholonomic=()):
    """q'' from Eq. (5) with M = I: q'' = a + A^T (A A^T)^+ (b - A a), a = Q."""
    q = list(coords)
    qd = [VELOCITY[c] for c in q]

    def ddt(e):  # total time derivative, without the q'' part
        return sp.diff(e, t) + sum(sp.diff(e, qi) * vi for qi, vi in zip(q, qd, strict=True))

    rows, rhs = [], []
    for phi in holonomic:
        phid = ddt(phi)
        rows.append([sp.diff(phid, v) for v in qd])
        rhs.append(-ddt(phid))
    for psi in nonholonomic:
        rows.append([sp.diff(psi, v) for v in qd])
        rhs.append(-ddt(psi))
    a = sp.Matrix(forces)
    if not rows:
        return list(a), None
    A, b = sp.Matrix(rows), sp.Matrix(rhs)
    G = A * A.T
    det = sp.simplify(G.det())
    Gp = G.inv() if det != 0 else G.pinv()
    qdd = a + A.T * Gp * (b - A * a)
    return list(qdd), det


def _is_zero(e):
    e = sp.simplify(e)
    if e == 0:
        return True
    # symbolic exponents (Ex 3): split x**(p-1) = x**p / x and treat x**p as a new symbol
    e = sp.expand_power_exp(sp.expand(e))
    pows = {w for w in e.atoms(sp.Pow) if w.exp.free_symbols and w.exp.is_Symbol}
    e = e.subs({w: sp.Dummy(positive=True) for w in pows})
    return sp.simplify(sp.together(e)) == 0


def _check():
    import time
    for key, entry in PAPER_EQUATIONS.items():
        t0 = time.time()
        sysd = SYSTEMS[key]
        assert [str(c) for c in sysd["coordinates"]] == entry["coordinates"], key
        der, det = explicit_acceleration(sysd["coordinates"], sysd["forces"],
                                         sysd["holonomic"], sysd["nonholonomic"])
        assert det is None or sp.simplify(det) != 0, key
        sub = entry["substitutions"]
        ok = all(_is_zero(a - b) for a, b in zip(der, entry["q_ddot"], strict=True))
        assert ok, f"{key}: q_ddot does not follow from Eq. (5)"
        if sub:
            der_c, _ = explicit_acceleration(
                sysd["coordinates"], sysd["forces"],
                [h.subs(sub) for h in sysd["holonomic"]],
                [n.subs(sub) for n in sysd["nonholonomic"]])
            pairs = zip(der_c, entry["q_ddot"], strict=True)
            assert all(sp.simplify(a - b.subs(sub)) == 0 for a, b in pairs), f"{key}: subs form"
        if key in PRINTED:
            same = all(pr is None or _is_zero(pr - c)
                       for pr, c in zip(PRINTED[key], entry["q_ddot"], strict=True))
            assert same == entry["printed_matches"], f"{key}: printed_matches flag is wrong"
        else:
            assert entry["printed_matches"] is None, key
        print(f"{key:15s} ok  ({entry['equation']}, printed_matches={entry['printed_matches']},"
              f" {time.time() - t0:.1f}s)")
    for key, alt in ALTERNATIVE_READINGS.items():
        sysd = alt["system"]
        der, _ = explicit_acceleration(sysd["coordinates"], sysd["forces"],
                                       sysd["holonomic"], sysd["nonholonomic"])
        assert all(_is_zero(a - b) for a, b in zip(der, alt["q_ddot"], strict=True)), key
        print(f"{key:15s} ok  (alternative reading reproduces the printed formula)")
    # f = sin with delta = 0 turns ex05 into ex05_sin; f = z, alpha = 1 turns it into ex09b
    nodamp = {delta_x: 0, delta_y: 0, delta_z: 0}
    for a, b in zip(PAPER_EQUATIONS["ex05"]["q_ddot"], _ex05_sin, strict=True):
        assert sp.simplify(substitute_f(a, sp.sin(z)).subs(nodamp) - b) == 0
    for a, b in zip(PAPER_EQUATIONS["ex05"]["q_ddot"], _ex09b, strict=True):
        assert sp.simplify(substitute_f(a, z).subs(alpha, 1) - b) == 0
    print("all checks passed")


if __name__ == "__main__":
    _check()
