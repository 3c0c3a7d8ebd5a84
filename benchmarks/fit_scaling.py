"""Fit scaling of the ``latest`` likelihood: sampling time and peak memory vs. log length.

``latest`` is fitted on sufficient statistics (counts per participant × rank cell), so a
longer log should not make a fit slower.  Cases (default population study_v1, seed 0):

- 1×, 10×, 100× the actions per participant: 22 participants with ``trials`` = 10, 100,
  1000 sessions each (the design's ``trials`` changed in memory; ≈ 218, 2,180, 21,800
  actions per participant);
- 1,000 participants with the design's 10 sessions each.

Each case is simulated here (`simulate_study`), written with `simulate.write_study`, and
fitted in a **fresh subprocess** that loads it (`logs.load`), builds the model input
(`studydata.from_study`), runs a 1-warm-up + 1-draw NUTS run (compilation), then the timed
run (population prior, ``--chains`` × (``--warmup`` + ``--draws``)); sampling = full −
compile.  The subprocess reports its own peak resident memory (``ru_maxrss``; XLA's buffers
are invisible to tracemalloc) and the leapfrog steps, so time per leapfrog step (one gradient)
separates the cost of the likelihood from the sampler's path length; and the max R-hat
(over the population parameters, and over every element) and min bulk and tail ESS.  Every
case runs once per hierarchy (``--hierarchies``: ``none`` for all non-centred, ``all`` for
all centred, or a comma-separated list of the attributes sampled centred, e.g.
``frequency,delay``).  Writes the section ``--section`` (default "Fit scaling") of
``benchmarks/RESULTS.md``.

Usage::

    python benchmarks/fit_scaling.py [--chains 4 --warmup 500 --draws 500]
        [--big-warmup 500 --big-draws 500] [--cases 1x 10x 100x 1000p]
        [--hierarchies none frequency,delay] [--section "Fit scaling"] [--no-write]
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).parent
CASES = {"1x": (22, 10), "10x": (22, 100), "100x": (22, 1000), "1000p": (1000, 10)}
#: variables without a participant dimension: the population parameters
POPULATION = (
    "mu",
    "tau",
    "L",
    "kappa_mean",
    "kappa_sd",
    "delay_shape_mean",
    "delay_shape_sd",
    "stray_rate",
)


def centred(hierarchy: str) -> tuple[str, ...]:
    """The attributes ``--hierarchies`` samples centred (``none``, ``all`` or a list)."""
    from teachermodel.attributes import ATTRIBUTES

    if hierarchy == "none":
        return ()
    return ATTRIBUTES if hierarchy == "all" else tuple(hierarchy.split(","))


def _child(path: str, chains: int, warmup: int, draws: int, hierarchy: str) -> None:
    import resource
    from functools import partial

    import arviz_base
    import arviz_stats
    import jax
    import numpy as np
    from numpyro.infer import MCMC, NUTS, init_to_uniform

    from teachermodel.model import make_config
    from teachermodel.model.teacher_v2 import DIMS, teacher_v2
    from teachermodel.study import arrays as studydata
    from teachermodel.study import logs

    t0 = time.perf_counter()
    study = logs.load(path)
    data = studydata.from_study(study)
    obs = data.observations("latest")
    prep_s = time.perf_counter() - t0
    config = make_config(chains=chains, warmup=warmup, draws=draws, likelihood="latest")
    spec = config.model.model_copy(
        update={
            "hierarchy": config.model.hierarchy.model_copy(update={"centred": centred(hierarchy)})
        }
    )
    model = partial(teacher_v2, config=spec, prior="population", likelihood="latest")
    method = "parallel" if jax.local_device_count() >= chains else "sequential"

    def run(n_warmup, n_draws):
        kernel = NUTS(
            model,
            init_strategy=init_to_uniform(radius=2.0),
            target_accept_prob=config.target_accept,
        )
        mcmc = MCMC(
            kernel,
            num_warmup=n_warmup,
            num_samples=n_draws,
            num_chains=chains,
            chain_method=method,
            progress_bar=False,
        )
        start = time.perf_counter()
        mcmc.run(jax.random.key(0), data.actions, obs, extra_fields=("num_steps", "diverging"))
        jax.block_until_ready(mcmc.get_samples())
        return mcmc, time.perf_counter() - start

    # the cost of one leapfrog step without the sampler: a jitted gradient of the potential
    from numpyro.infer.util import initialize_model

    info = initialize_model(
        jax.random.key(1),
        model,
        model_args=(data.actions, obs),
        init_strategy=init_to_uniform(radius=2.0),
    )
    grad = jax.jit(jax.value_and_grad(info.potential_fn))
    params = info.param_info.z
    jax.block_until_ready(grad(params))
    n_grad, g0 = 0, time.perf_counter()
    while n_grad < 20 or time.perf_counter() - g0 < 2.0:
        jax.block_until_ready(grad(params))
        n_grad += 1
    grad_ms = 1e3 * (time.perf_counter() - g0) / n_grad

    _, compile_s = run(1, 1)
    mcmc, full_s = run(warmup, draws)
    steps = np.asarray(mcmc.get_extra_fields()["num_steps"])
    samples = mcmc.get_samples(group_by_chain=True)
    names = [*POPULATION, "theta", "kappa", "delay_shape"]
    post = arviz_base.dict_to_dataset({v: np.asarray(samples[v]) for v in names}, dims=DIMS)
    worst = {}
    for key, stat, chosen in (
        ("rhat_max", arviz_stats.rhat(post), names),
        ("rhat_population_max", arviz_stats.rhat(post), POPULATION),
        ("ess_bulk_min", arviz_stats.ess(post, method="bulk"), names),
        ("ess_tail_min", arviz_stats.ess(post, method="tail"), names),
    ):
        values = np.concatenate([stat[v].values.ravel() for v in chosen])
        worst[key] = float(np.nanmax(values) if "rhat" in key else np.nanmin(values))
    print(
        json.dumps(
            {
                "participants": len(study.participants),
                "actions": len(study.actions),
                "presses": len(study.presses),
                "prep_s": prep_s,
                "grad_ms": grad_ms,
                "compile_s": compile_s,
                "full_s": full_s,
                "sampling_s": max(full_s - compile_s, 1e-9),
                "draw_steps": int(steps.sum()),
                "steps_mean": float(steps.mean()),
                "divergences": int(np.asarray(mcmc.get_extra_fields()["diverging"]).sum()),
                "chain_method": method,
                **worst,
                "maxrss_mib": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024,
            }
        ),
        flush=True,
    )


def _simulate(out: Path, participants: int, trials: int) -> float:
    from teachermodel.study import simulate
    from teachermodel.study.population import load_population

    pop = load_population(None)
    pop = pop.model_copy(update={"design": pop.design.model_copy(update={"trials": trials})})
    start = time.perf_counter()
    sim = simulate.simulate_study(participants, 0, pop)
    simulate.write_study(out, sim, seed=0, population=pop)
    return time.perf_counter() - start


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=500)
    parser.add_argument("--draws", type=int, default=500)
    parser.add_argument("--big-warmup", type=int, default=500, help="for 1000 participants")
    parser.add_argument("--big-draws", type=int, default=500, help="for 1000 participants")
    parser.add_argument("--cases", nargs="+", default=list(CASES), choices=list(CASES))
    parser.add_argument("--hierarchies", nargs="+", default=["none"])
    parser.add_argument(
        "--section",
        default="Fit scaling",
        help="the RESULTS.md section written (e.g. one per run of 1000p)",
    )
    parser.add_argument("--no-write", action="store_true", help="print only")
    parser.add_argument("--child", nargs=5, help=argparse.SUPPRESS)
    args = parser.parse_args(argv)
    if args.child:
        path, c, w, d, param = args.child
        return _child(path, int(c), int(w), int(d), param)

    start = time.perf_counter()
    rows = {}
    with tempfile.TemporaryDirectory() as tmp:
        for name in args.cases:
            n_p, trials = CASES[name]
            path = Path(tmp) / name
            sim_s = _simulate(path, n_p, trials)
            warmup, draws = (
                (args.big_warmup, args.big_draws) if name == "1000p" else (args.warmup, args.draws)
            )
            for param in args.hierarchies:
                proc = subprocess.run(
                    [
                        sys.executable,
                        __file__,
                        "--child",
                        str(path),
                        str(args.chains),
                        str(warmup),
                        str(draws),
                        param,
                    ],
                    capture_output=True,
                    text=True,
                    check=True,
                )
                r = json.loads(proc.stdout.strip().splitlines()[-1])
                r.update(
                    case=name,
                    trials=trials,
                    sim_s=sim_s,
                    warmup=warmup,
                    draws=draws,
                    hierarchy=param,
                )
                r["per_iter_ms"] = 1e3 * r["sampling_s"] / (args.chains * (warmup + draws))
                print(r, flush=True)
                rows[name, param] = r
    wall = time.perf_counter() - start

    lines = [
        "| case | centred | participants | sessions each | actions | presses | "
        "warm-up + draws | "
        "gradient ms | gradient ratio vs 1× | compile s | sampling s | ms per iteration | "
        "mean leapfrog steps | sampling ratio vs 1× | per-iteration ratio | peak RSS MiB | "
        "divergences | max R-hat population | max R-hat | min bulk ESS | min tail ESS |",
        "|" + "---|" * 21,
    ]
    for (name, param), r in rows.items():
        base = rows.get(("1x", param))
        ratio = f"{r['sampling_s'] / base['sampling_s']:.2f}" if base else ""
        iratio = f"{r['per_iter_ms'] / base['per_iter_ms']:.2f}" if base else ""
        gratio = f"{r['grad_ms'] / base['grad_ms']:.2f}" if base else ""
        lines.append(
            f"| {name} | {param} | {r['participants']} | {r['trials']} | {r['actions']} | "
            f"{r['presses']} | {r['warmup']} + {r['draws']} | {r['grad_ms']:.3f} | {gratio} | "
            f"{r['compile_s']:.1f} | "
            f"{r['sampling_s']:.1f} | {r['per_iter_ms']:.1f} | {r['steps_mean']:.1f} | "
            f"{ratio} | {iratio} | {r['maxrss_mib']:.0f} | {r['divergences']} | "
            f"{r['rhat_population_max']:.3f} | {r['rhat_max']:.3f} | {r['ess_bulk_min']:.0f} | "
            f"{r['ess_tail_min']:.0f} |"
        )
    text = (
        "Default population study_v1 simulated with seed 0 and the design's `trials` set to "
        "10 / 100 / 1000 sessions per participant (1× / 10× / 100× the actions), plus 1,000 "
        "participants × 10 sessions; each fit in a fresh subprocess (population prior, "
        f"{args.chains} chains, ratios against 1× of the same hierarchy, NUTS only, no "
        "predictive checks); gradient = one jitted value-and-gradient of the potential (the "
        "cost of a leapfrog step, mean over ≥ 20 calls and ≥ 2 s); compile = a 1+1 run, "
        "sampling = full run − compile; peak RSS = the subprocess's `ru_maxrss` (includes "
        "loading the study and building the sufficient statistics); R-hat over the population "
        "parameters (mu, tau, L, κ and σ_δ hyperparameters, stray rate) and over every element "
        f"(also theta, kappa, delay_shape). Wall time {wall:.0f} s in all.\n\n" + "\n".join(lines)
    )
    if args.no_write:
        print(text)
    else:
        from report import write_section

        print(write_section(args.section, text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
