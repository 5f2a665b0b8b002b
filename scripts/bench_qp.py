"""Per-solve time and accuracy of daqp, proxsuite (dense) and quadprog on the IK-step QP.

The QP has the shape of one constrained differential-IK step: n = 8 (7 joint rates + path-speed
scale alpha), min 0.5 x'Hx + f'x, H = A'WA + lambda I (A 6x8, W diagonal, lambda 1e-6..1e-3),
f = -A'Wb; |qdot_i| <= 2, 0 <= alpha <= 1, m in {2, 10, 30} rows G x <= h (feasible by
construction, some active at the optimum); with and without one equality row. Each case is a
closed, slowly drifting sequence of T problems (like consecutive IK steps) solved in turn 20000
times after a warm-up, each call timed with time.perf_counter_ns (median, p90). Each solver is
called through its own Python API (no qpsolvers), in its fastest documented repeated-call mode:
daqp.solve; daqp.Model set up once, then update + solve (keeps the last active set); a proxsuite
dense QP set up once, then update + solve warm-started from the last result; quadprog.solve_qp.
The last timed solve of each problem is checked: solver status, KKT (stationarity, dual sign,
complementarity, primal feasibility; max abs residual <= 1e-8), and |x - consensus| <= 5e-8 with
consensus the elementwise median of all solvers, so passing solvers agree pairwise to 1e-7.

Usage: pip install daqp proxsuite quadprog; python scripts/bench_qp.py
"""

from __future__ import annotations

import importlib.metadata as md
import time

import numpy as np

N, T, WARMUP, SOLVES = 8, 200, 2000, 20000
KKT_TOL, AGREE_TOL = 1e-8, 1e-7
DAQP_SET = dict(primal_tol=1e-10)  # the default 1e-6 leaves ~1e-8 complementarity residuals here


def trajectory(rng, m, neq):
    """T problems on a closed drift, each a dict; C x <= d stacks upper bounds, lower bounds, G."""
    A0, A1, A2 = rng.standard_normal((3, 6, N)) * np.array([1.0, 0.15, 0.15])[:, None, None]
    W, (G0, G1) = np.diag(rng.uniform(0.5, 2.0, 6)), rng.standard_normal((2, m, N))
    x0c, d0, d1 = np.r_[rng.uniform(-1.2, 1.2, N - 1), 0.5], rng.standard_normal(N) * 2, rng.standard_normal(N)
    slack, E = rng.uniform(0.01, 0.3, m), rng.standard_normal((neq, N))
    lo, up = np.r_[-2.0 * np.ones(N - 1), 0.0], np.r_[2.0 * np.ones(N - 1), 1.0]
    probs = []
    for th in 2 * np.pi * np.arange(T) / T:
        A = A0 + A1 * np.cos(th) + A2 * np.sin(th)
        G = G0 + 0.2 * G1 * np.sin(th)
        G /= np.linalg.norm(G, axis=1, keepdims=True)
        x0 = x0c + 0.3 * np.sin(th + np.arange(N))  # strictly feasible point (alpha in 0.2..0.8)
        b = A @ (x0 + d0 + d1 * np.cos(th))  # target beyond x0: bounds and rows become active
        H = A.T @ W @ A + 10 ** (-4.5 + 1.5 * np.sin(th)) * np.eye(N)  # lambda 1e-6..1e-3
        p = dict(H=H, f=-A.T @ W @ b, G=G, h=G @ x0 + slack, lo=lo, up=up, E=E, e=E @ x0)
        probs.append(p | dict(C=np.vstack([np.eye(N), -np.eye(N), G]), d=np.r_[up, -lo, p["h"]]))
    return probs


def kkt(p, x, y, nu):
    """Max abs KKT residual for C x <= d (multiplier y) and E x = e (nu)."""
    s, r = p["C"] @ x - p["d"], p["H"] @ x + p["f"] + p["C"].T @ y + p["E"].T @ nu
    eq = np.abs(p["E"] @ x - p["e"]).max(initial=0.0)
    return max(np.abs(r).max(), -y.min(), np.abs(y * s).max(), s.max(), eq, 0.0)


def split(z):  # signed two-sided multiplier (+ upper, - lower) -> y of [upper rows; lower rows]
    return np.r_[np.maximum(z, 0.0), np.maximum(-z, 0.0)]


def one_sided(z):  # multiplier of rows G x <= h, and its wrong-sign part (a residual)
    return np.maximum(z, 0.0), np.maximum(-z, 0.0).max(initial=0.0)


def make_daqp(probs, neq, model):
    import daqp

    def data(p):  # first N bounds are simple bounds; equality via sense 5
        bl = np.r_[p["lo"], p["e"], np.full(len(p["h"]), -1e30)]
        sense = np.r_[np.zeros(N), 5 * np.ones(neq), np.zeros(len(p["h"]))].astype(np.intc)
        return p["H"], p["f"], np.vstack([p["E"], p["G"]]), np.r_[p["up"], p["e"], p["h"]], bl, sense

    def unpack(out):  # lam: [bounds; equality; rows G], signed
        lam = out[3]["lam"]
        yg, neg = one_sided(lam[N + neq :])
        return out[0], np.r_[split(lam[:N]), yg], lam[N : N + neq], neg, out[2] == 1

    ins = [data(p) for p in probs]
    if not model:
        return ins, lambda a: daqp.solve(*a, **DAQP_SET), unpack
    mdl = daqp.Model()
    mdl.settings = DAQP_SET
    mdl.setup(*ins[0])

    def call(a):  # sense omitted: the previous active set is kept as the warm start
        mdl.update(H=a[0], f=a[1], A=a[2], bupper=a[3], blower=a[4])
        return mdl.solve()

    return ins, call, unpack


def make_proxsuite(probs, neq):
    from proxsuite import proxqp

    m = len(probs[0]["h"])
    qp = proxqp.dense.QP(N, neq, m, True)  # box_constraints=True: l_box <= x <= u_box
    st = qp.settings  # tight, with the duality-gap test: the default stop (eps_abs 1e-5) misses KKT 1e-8
    st.eps_abs, st.eps_rel, st.check_duality_gap, st.eps_duality_gap_abs, st.eps_duality_gap_rel = 1e-10, 0.0, True, 1e-10, 0.0
    st.eps_primal_inf = 1e-12  # the default 1e-4 declares feasible m=30 problems infeasible
    st.initial_guess = proxqp.InitialGuess.WARM_START_WITH_PREVIOUS_RESULT
    eqs = [(p["E"], p["e"]) if neq else (None, None) for p in probs]
    ins = [(p["H"], p["f"], *eq, p["G"], np.full(m, -1e20), p["h"], p["lo"], p["up"]) for p, eq in zip(probs, eqs, strict=True)]
    qp.init(*ins[0])

    def call(a):
        qp.update(*a)
        qp.solve()
        r = qp.results
        return r.x.copy(), r.z.copy(), r.y.copy(), r.info.status == proxqp.PROXQP_SOLVED

    def unpack(out):  # z: [rows G; box], signed
        yg, neg = one_sided(out[1][:m])
        return out[0], np.r_[split(out[1][m:]), yg], out[2], neg, out[3]

    return ins, call, unpack


def make_quadprog(probs, neq):
    import quadprog  # min 0.5 x'Gx - a'x  s.t.  C'x >= b, the first meq rows equalities

    ins = [(p["H"], -p["f"], np.vstack([p["E"], -p["C"]]).T.copy(), np.r_[p["e"], -p["d"]], neq) for p in probs]
    return ins, lambda a: quadprog.solve_qp(*a), lambda out: (out[0], out[4][neq:], -out[4][:neq], 0.0, True)


SOLVERS = {  # name: (package, factory of (inputs per problem, call, unpack to (x, y, nu, wrong-sign, ok)))
    "daqp.solve": ("daqp", lambda pr, neq: make_daqp(pr, neq, False)),
    "daqp.Model": ("daqp", lambda pr, neq: make_daqp(pr, neq, True)),
    "proxsuite": ("proxsuite", make_proxsuite),
    "quadprog": ("quadprog", make_quadprog),
}


def run(ins, call, unpack, probs):
    times, outs = np.empty(SOLVES, np.int64), [None] * T
    for i in range(WARMUP):
        call(ins[i % T])
    pc = time.perf_counter_ns
    for i in range(SOLVES):  # only the solver call (with its update) is inside the window
        a = ins[i % T]
        t0 = pc()
        outs[i % T] = call(a)
        times[i] = pc() - t0
    sols = [unpack(out) for out in outs]
    res = max(max(kkt(p, x, y, nu), neg) for p, (x, y, nu, neg, _) in zip(probs, sols, strict=True))
    ok = all(bool(s[4]) for s in sols)
    return np.median(times) / 1e3, np.percentile(times, 90) / 1e3, res, ok, np.array([s[0] for s in sols])


def main():
    vers = {}
    for pkg in ("daqp", "proxsuite", "quadprog"):
        try:
            vers[pkg] = md.version(pkg)
        except md.PackageNotFoundError:
            print(f"{pkg}: not installed, skipped")
    rng, rows, pair = np.random.default_rng(0), [], 0.0
    print(f"{'solver':<12}{'version':<9}{'m':>7}{'act':>5}{'median us':>11}{'p90 us':>8}{'max KKT':>9}{'max dx':>9}  check")
    for neq in (0, 1):
        for m in (2, 10, 30):
            probs = trajectory(rng, m, neq)
            res = {k: run(*mk(probs, neq), probs) for k, (pkg, mk) in SOLVERS.items() if pkg in vers}
            ref = np.median([r[4] for r in res.values()], axis=0)  # consensus solution
            act = np.mean([np.sum(p["C"] @ x - p["d"] > -1e-9) for p, x in zip(probs, ref, strict=True)])
            goods = []
            for name, (med, p90, kr, ok, xs) in res.items():
                dx = np.abs(xs - ref).max()
                good = ok and kr <= KKT_TOL and dx <= AGREE_TOL / 2
                case, ver, flag = f"{m}+{neq}eq" if neq else str(m), vers[SOLVERS[name][0]], "ok" if good else "FAIL"
                print(f"{name:<12}{ver:<9}{case:>7}{act:>5.1f}{med:>11.2f}{p90:>8.2f}{kr:>9.1e}{dx:>9.1e}  {flag}")
                rows.append((name, med, good))
                goods += [xs] if good else []
            pair = max([pair] + [np.abs(a - b).max() for a in goods for b in goods])
    names = list(dict.fromkeys(r[0] for r in rows))
    passed = [n for n in names if all(r[2] for r in rows if r[0] == n)]
    worst = {n: max(r[1] for r in rows if r[0] == n) for n in names}
    print("failed a check:", ", ".join(n for n in names if n not in passed) or "none")
    best = min(passed, key=worst.get, default=None)
    verdict = f"{best} is the fastest solver passing every check (its slowest median {worst.get(best, 0):.2f} us; "
    print("verdict:", verdict + f"passing solvers agree to {pair:.1e})" if best else "no solver passed every check")


if __name__ == "__main__":
    main()
