"""Where a 100-pose identification spends its time: cProfile of ``robotcal.identify`` on the
iiwa 7 modified-DH problem (bench/iiwa_problem.py: 28 row parameters, 0.02 mm noise).

``python bench/profile_identify.py [--poses 100] [--repeat 20] [--top 25]`` prints the functions
with the most time (own and cumulative), once on one BLAS thread and once with the library's
default threads, and the CPU time of one identification and of the small-N kinematics calls
(one FK call and one parameter Jacobian of one pose). ``--phases`` prints instead the CPU time of
each phase of one identification (:data:`PHASES`), on one BLAS thread. ``--versus-plain`` prints instead the
CPU time of one identification (default, and ``prior="off"``) against bench/plain_gn.py's, on one BLAS thread:
the minimum over ``--repeat`` interleaved batches of one call each (on a loaded machine a short batch is the
likelier to run unpreempted), and the ratios.
"""

from __future__ import annotations

import argparse
import cProfile
import importlib
import io
import os
import pstats
import time

from threadpoolctl import threadpool_limits

import iiwa_problem
import robotcal
from robotcal.kinematics import compile_chain


def cpu_per_call(fn, repeat: int) -> float:
    """Smallest CPU time of one call of ``fn`` (s) over ``repeat`` batches of calls."""
    fn()
    best = float("inf")
    for _ in range(5):
        t = time.process_time()
        for _ in range(repeat):
            fn()
        best = min(best, (time.process_time() - t) / repeat)
    return best


def profile(problem: iiwa_problem.Problem, repeat: int, top: int) -> None:
    run = lambda: robotcal.identify(problem.model, problem.fit, iiwa_problem.ROW_PARAMETERS)  # noqa: E731
    run()
    prof = cProfile.Profile()
    prof.enable()
    for _ in range(repeat):
        run()
    prof.disable()
    for key in ("tottime", "cumulative"):
        out = io.StringIO()
        pstats.Stats(prof, stream=out).sort_stats(key).print_stats(top)
        print("\n".join(line for line in out.getvalue().splitlines() if line.strip())[:6000])


PHASES = (
    ("identification._solve", "_start", "the problem: data, space, parameter selection"),
    ("identification._solve", "_start_report", "the start's Jacobian and identifiability analysis"),
    (
        "identification._fixed_point",
        "estimate_prior",
        "the prior's scale (marginal likelihood), at the start and the solution",
    ),
    ("identification._prior", "evidence_fixed_point", "of which: the marginal likelihood's fixed point"),
    ("identification._prior", "marginal_factors", "of which: the quadrature over the families' factors"),
    ("identification._fixed_point", "solve", "the Gauss-Newton iterations"),
    ("identification._steps", "least_squares", "of which: the steps' QR triangle and pivoted QR"),
    ("identification._fixed_point", "_judge", "the base set judged again at the solution"),
    ("identification._solve", "build_result", "covariance, warnings (the structural check), outlier scores"),
    ("identification._problem", "Problem.residuals", "of which: residuals and Jacobians (kinematics)"),
)
"""(module, function, what) of the phases of one identification that ``--phases`` times."""


def phases(problem: iiwa_problem.Problem, repeat: int) -> None:
    """CPU time per identification of each of :data:`PHASES` (the functions wrapped, nested times included)."""
    spent = dict.fromkeys([p[1] for p in PHASES], 0.0)
    for mod, name, _ in PHASES:
        owner = importlib.import_module(f"robotcal.{mod}")
        cls, _, attr = name.rpartition(".")
        where = getattr(owner, cls) if cls else owner
        fn = getattr(where, attr)

        def timed(*a, _fn=fn, _name=name, **k):  # type: ignore[no-untyped-def]
            t = time.process_time()
            try:
                return _fn(*a, **k)
            finally:
                spent[_name] += time.process_time() - t

        setattr(where, attr, timed)
    run = lambda: robotcal.identify(problem.model, problem.fit, iiwa_problem.ROW_PARAMETERS)  # noqa: E731
    run()
    spent.update(dict.fromkeys(spent, 0.0))
    t = time.process_time()
    for _ in range(repeat):
        run()
    total = (time.process_time() - t) / repeat
    print(f"== phases of one identification, CPU ms (of {total * 1e3:.2f} ms; the wrappers add a little)")
    for _, name, what in PHASES:
        print(f"{spent[name] / repeat * 1e3:8.2f}  {name}: {what}")


def versus_plain(problem: iiwa_problem.Problem, repeat: int) -> None:
    """CPU time of one identification, default and prior="off", and of the plain Gauss-Newton: interleaved minima."""
    import plain_gn

    model, data, rows = problem.model, problem.fit, iiwa_problem.ROW_PARAMETERS
    start = iiwa_problem.mdh_matrix(model, model.parameters)
    fits = {
        "robotcal": lambda: robotcal.identify(model, data, rows),
        "robotcal prior=off": lambda: robotcal.identify(model, data, rows, prior="off"),
        "plain numpy GN": lambda: plain_gn.fit(start, data.q, data.position),
    }
    best = dict.fromkeys(fits, float("inf"))
    for fit in fits.values():
        fit()
    for _ in range(repeat):
        for name, fit in fits.items():
            t = time.process_time()
            fit()
            best[name] = min(best[name], time.process_time() - t)
    plain = best["plain numpy GN"]
    print(f"== {len(data)} poses, CPU ms on one BLAS thread, min of {repeat} interleaved calls; load {os.getloadavg()}")
    for name, t in best.items():
        print(f"{t * 1e3:8.2f}  {name} (x{t / plain:.2f} the plain GN)")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--poses", type=int, default=100)
    ap.add_argument("--repeat", type=int, default=20)
    ap.add_argument("--top", type=int, default=25)
    ap.add_argument("--phases", action="store_true", help="only the CPU time of each phase, on one BLAS thread")
    ap.add_argument("--versus-plain", action="store_true", help="only identify's CPU time against the plain GN's")
    args = ap.parse_args()
    problem = iiwa_problem.make(args.poses)
    if args.versus_plain:
        with threadpool_limits(limits=1, user_api="blas"):
            versus_plain(problem, args.repeat)
        return
    if args.phases:
        with threadpool_limits(limits=1, user_api="blas"):
            phases(problem, args.repeat)
        return
    chain = compile_chain(problem.model)
    q1 = problem.fit.q[:1]
    for label, limit in (("one BLAS thread", 1), ("default BLAS threads", None)):
        with threadpool_limits(limits=limit, user_api="blas"):
            ident = cpu_per_call(lambda: robotcal.identify(problem.model, problem.fit, iiwa_problem.ROW_PARAMETERS), 5)
            fk = cpu_per_call(lambda: robotcal.forward_kinematics(chain, q1), 200)
            jac = cpu_per_call(lambda: robotcal.parameter_jacobian(chain, q1), 200)
            print(
                f"== {label}: identify {args.poses} poses {ident * 1e3:.2f} ms CPU; "
                f"N=1 FK {fk * 1e6:.1f} us, parameter Jacobian {jac * 1e6:.1f} us"
            )
            profile(problem, args.repeat, args.top)


if __name__ == "__main__":
    main()
