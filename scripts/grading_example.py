#!/usr/bin/env python3
"""Writes an NDJSON file of student answers to c2d problems, one `grade` line each, for
`pulso batch` (docs/GRADING.md).

    scripts/grading_example.py [N] [SEED] > answers.ndjson      # N = 1000 by default
    pulso batch < answers.ndjson > grades.ndjson

Every line is {"id": "student-0042/q1", "op": "grade", "params": {"op": "c2d", "params":
{...the problem...}, "answer": {"system": "<what the student typed>"}}}. The problems are four
textbook families whose discretisations have closed forms (so this script needs nothing but
Python 3), and the answers a realistic mix of right ones (rounded to 4 or 5 significant
digits, factored or expanded, scaled, in powers of z^-1) and classic mistakes (the z^-N of a
delay dropped, the gain or a pole wrong, the continuous G(s) handed in, the sample time
wrong, a typo). No expected scores are written: pulso computes the reference itself; the
last part of the id (`.../exact5`, `.../no_delay`) says what kind of answer it is.
"""

import json
import math
import random
import sys


def g(x, digits=5):
    """x with `digits` significant digits, as a student writes it."""
    return f"{x:.{digits}g}"


def poly(roots_or_coeffs, var="z", digits=5):
    """(z - p) factors of real roots: '(z - 0.60653)(z - 0.13533)'."""
    out = []
    for p in roots_or_coeffs:
        if p == 0:
            out.append(var)
        elif p > 0:
            out.append(f"({var} - {g(p, digits)})")
        else:
            out.append(f"({var} + {g(-p, digits)})")
    return "".join(out) if len(out) > 1 else out[0]


def problem(rng):
    """A random problem: (family, params of c2d, gain K, numerator zero or None, poles, delay
    samples, continuous expression) with the exact discrete answer K (z - zero)/prod(z - p)."""
    fam = rng.choice(["lag", "pulse2", "delayed_lag", "integrator"])
    T = rng.choice([0.05, 0.1, 0.2, 0.25, 0.5, 1.0])
    if fam == "lag":
        K = rng.choice([1, 2, 3, 5, 10])
        a = rng.choice([0.5, 1, 2, 3, 4])
        p = math.exp(-a * T)
        sys_expr = f"{K}/(s+{a})"
        return fam, {"system": {"expr": sys_expr}, "ts": T, "method": "zoh"}, K / a * (1 - p), None, [p], 0, sys_expr
    if fam == "pulse2":
        K = rng.choice([2, 6, 12])
        a, b = rng.choice([(1, 4), (1, 2), (2, 5), (0.5, 3)])
        pa, pb = math.exp(-a * T), math.exp(-b * T)
        sys_expr = f"{K}/((s+{a})*(s+{b}))"
        gain = K / (b - a) * (pa - pb)
        return fam, {"system": {"expr": sys_expr}, "ts": T, "method": "pulse"}, gain, 0.0, [pa, pb], 0, sys_expr
    if fam == "delayed_lag":
        K = rng.choice([1, 2, 5])
        a = rng.choice([1, 2, 3])
        N = rng.choice([1, 2, 3])
        tau = N * T
        p = math.exp(-a * T)
        sys_expr = f"{K}*exp(-{g(tau, 6)}*s)/(s+{a})"
        return fam, {"system": {"expr": sys_expr}, "ts": T, "method": "zoh"}, K / a * (1 - p), None, [p], N, sys_expr
    # integrator: K/(s(s+a)), zoh
    K = rng.choice([1, 2, 3])
    a = rng.choice([1, 2, 4])
    e = math.exp(-a * T)
    b1 = K / a**2 * (a * T - 1 + e)
    b0 = K / a**2 * (1 - e - a * T * e)
    sys_expr = f"{K}/(s*(s+{a}))"
    return fam, {"system": {"expr": sys_expr}, "ts": T, "method": "zoh"}, b1, -b0 / b1, [1.0, e], 0, sys_expr


def answer(rng, gain, zero, poles, N, cont, T):
    """What a student hands in, and a label for it."""
    kind = rng.choices(
        ["exact5", "round4", "expanded", "scaled", "zinv", "no_delay", "wrong_gain",
         "wrong_pole", "continuous", "wrong_ts", "typo"],
        weights=[20, 15, 10, 5, 5, 8, 8, 8, 6, 5, 10],
    )[0]
    if kind == "no_delay" and N == 0:
        kind = "exact5"
    digits = 4 if kind == "round4" else 5
    num = g(gain, digits)
    if zero is not None:
        num += "*" + poly([zero], digits=digits)
    den = poly(poles, digits=digits)
    delay = f"z^-{N} * " if N else ""
    spec = {"system": f"{delay}{num}/({den})"}
    if kind == "expanded":
        c = [1.0]
        for p in poles:
            c = [x - p * y for x, y in zip(c + [0.0], [0.0] + c)]
        terms = " ".join(
            f"{'+' if x >= 0 else '-'} {g(abs(x))}*z^{len(c) - 1 - i}" for i, x in enumerate(c) if i > 0
        )
        spec = {"system": f"{delay}{num}/(z^{len(c) - 1} {terms})"}
    elif kind == "scaled":
        spec = {"system": f"{delay}{g(2 * gain)}{'*' + poly([zero]) if zero is not None else ''}/(2*{den})"}
    elif kind == "zinv":
        # K (z - z0) / prod(z - p) written in z^-1: divide through by z^n
        n = len(poles)
        m = 0 if zero is None else 1
        zf = "" if zero is None else (f"*(1 - {g(zero)}*z^-1)" if zero >= 0 else f"*(1 + {g(-zero)}*z^-1)")
        dens = "*".join(f"(1 - {g(p)}*z^-1)" for p in poles)
        spec = {"system": f"{g(gain)}*z^-{n - m + N}{zf}/({dens})"}
    elif kind == "no_delay":
        spec = {"system": f"{num}/({den})"}
    elif kind == "wrong_gain":
        spec = {"system": f"{delay}{g(gain * rng.choice([0.5, 2, -1, 1.1]))}{'*' + poly([zero]) if zero is not None else ''}/({den})"}
    elif kind == "wrong_pole":
        bad = [p if i else p ** rng.choice([0.5, 2.0]) for i, p in enumerate(poles)]
        if bad == poles or bad[0] == 1.0:
            bad = [p * 0.9 for p in poles]
        spec = {"system": f"{delay}{num}/({poly(bad)})"}
    elif kind == "continuous":
        spec = {"system": {"expr": cont}}
    elif kind == "wrong_ts":
        spec = {"system": {"expr": f"{delay}{num}/({den})", "ts": T * 2}}
    elif kind == "typo":
        spec = {"system": f"{delay}{num}/({den}"}
    return kind, spec


def main():
    n = int(sys.argv[1]) if len(sys.argv) > 1 else 1000
    rng = random.Random(int(sys.argv[2]) if len(sys.argv) > 2 else 7)
    out = sys.stdout
    for i in range(n):
        fam, params, gain, zero, poles, N, cont = problem(rng)
        kind, ans = answer(rng, gain, zero, poles, N, cont, params["ts"])
        line = {
            "id": f"student-{i // 4 + 1:04d}/q{i % 4 + 1}/{fam}/{kind}",
            "op": "grade",
            "params": {"op": "c2d", "params": params, "answer": ans},
        }
        out.write(json.dumps(line, separators=(",", ":")) + "\n")


if __name__ == "__main__":
    main()
