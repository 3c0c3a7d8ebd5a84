"""Fit speed: wall time after compilation and ESS per second of a teacher_v1 NUTS fit.

The study is the bundled simulated one (22 participants, seed 0, ``teachermodel/data/
catch_study``).  For each likelihood, in one process:

1. a 1-warm-up, 1-draw NUTS run measures the compile time (NumPyro recompiles per run);
2. the full run (``--chains`` × (``--warmup`` + ``--draws``), parallel chains; default
   `FitConfig`'s) is timed;
   sampling time = full − compile;
3. ESS (bulk and tail, ArviZ) of ``mu``, ``tau``, every participant's ``theta`` (completed
   by `teachermodel.model.complete_posterior`: the summed-out sign of logit B drawn; logit F
   stays continuous, before F = 1 is set, and is drawn from its conditional prior where
   F = 1), ``kappa``, ``delay_shape`` and
   ``answers_all_prob``: the minimum and the median, divided by the sampling time; R-hat,
   divergences;
4. ``fit.run`` end to end (NUTS + prior + predictive checks + DataTree) with the same
   settings is timed too when ``--end-to-end`` is given.

Appends a dated section to ``benchmarks/RESULTS.md``.  Usage::

    python benchmarks/fit_speed.py [--chains 4 --warmup 1000 --draws 2000]
                                   [--likelihood latest attribution] [--end-to-end]
"""

from __future__ import annotations

import argparse
import os
import platform
import time
from datetime import date
from functools import partial
from pathlib import Path

from teachermodel import fit  # first: host devices for parallel chains
from teachermodel.priors import MODEL_VERSION

HERE = Path(__file__).parent


def _measure(study, likelihood: str, chains: int, warmup: int, draws: int, seed: int) -> dict:
    import arviz_base
    import arviz_stats
    import jax
    import numpy as np
    from numpyro.infer import MCMC, NUTS, init_to_uniform

    from teachermodel import studydata
    from teachermodel.model import DIMS, complete_posterior, teacher_v1
    from teachermodel.priors import ATTRIBUTES

    config = fit.make_config(chains=chains, warmup=warmup, draws=draws, likelihood=likelihood)
    data = studydata.from_study(study)
    band = (data.attribution_band(config.model.attribution.max_delay)
            if likelihood == "attribution" else None)
    model = partial(teacher_v1, config=config.model, prior="population", likelihood=likelihood,
                    band=band)
    method = "parallel" if jax.local_device_count() >= chains else "sequential"

    def run(n_warmup, n_draws, key):
        kernel = NUTS(model, init_strategy=init_to_uniform(radius=2.0),
                      target_accept_prob=config.target_accept)
        mcmc = MCMC(kernel, num_warmup=n_warmup, num_samples=n_draws, num_chains=chains,
                    chain_method=method, progress_bar=False)
        start = time.perf_counter()
        mcmc.run(jax.random.key(key), data.design, data.observations(likelihood),
                 extra_fields=("num_steps", "diverging"))
        jax.block_until_ready(mcmc.get_samples())
        return mcmc, time.perf_counter() - start

    _, compile_s = run(1, 1, seed)
    mcmc, full_s = run(warmup, draws, seed)
    sampling_s = max(full_s - compile_s, 1e-9)
    # ESS of the completed draws: the summed-out sign of logit B drawn from its conditional
    samples = complete_posterior(jax.random.key(seed + 1), mcmc.get_samples(group_by_chain=True))
    names = [v for v in ("mu", "tau", "theta", "kappa", "delay_shape", "answers_all_prob")
             if v in samples]
    post = arviz_base.dict_to_dataset(
        {v: np.asarray(samples[v]) for v in names}, dims=DIMS,
        coords={"participant": list(data.design.participants), "attribute": list(ATTRIBUTES)})
    ess = arviz_stats.ess(post, method="bulk")
    tail = arviz_stats.ess(post, method="tail")
    rhat = arviz_stats.rhat(post)
    ess_all = np.concatenate([ess[v].values.ravel() for v in names])
    tail_all = np.concatenate([tail[v].values.ravel() for v in names])
    rhat_all = np.concatenate([rhat[v].values.ravel() for v in names])
    steps = np.asarray(mcmc.get_extra_fields()["num_steps"])
    return {
        "likelihood": likelihood,
        "chain_method": method,
        "compile_s": compile_s,
        "full_s": full_s,
        "sampling_s": sampling_s,
        "ess_min": float(ess_all.min()),
        "ess_median": float(np.median(ess_all)),
        "tail_min": float(np.nanmin(tail_all)),
        "rhat_max": float(rhat_all.max()),
        "divergences": int(np.asarray(mcmc.get_extra_fields()["diverging"]).sum()),
        "steps_mean": float(steps.mean()),
    }


def main(argv=None) -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--chains", type=int, default=4)
    parser.add_argument("--warmup", type=int, default=fit.FitConfig().warmup)
    parser.add_argument("--draws", type=int, default=fit.FitConfig().draws)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--likelihood", nargs="+", default=["latest"],
                        choices=["latest", "attribution"])
    parser.add_argument("--end-to-end", action="store_true")
    parser.add_argument("--no-write", action="store_true", help="print only")
    args = parser.parse_args(argv)

    from teachermodel import logs
    from teachermodel.simulate import bundled_study_path

    study = logs.load(bundled_study_path())
    n_p, n_actions = len(study.participants), len(study.actions)
    rows = []
    for likelihood in args.likelihood:
        r = _measure(study, likelihood, args.chains, args.warmup, args.draws, args.seed)
        print(r, flush=True)
        rows.append(r)
    end_to_end = None
    if args.end_to_end:
        config = fit.make_config(chains=args.chains, warmup=args.warmup, draws=args.draws)
        start = time.perf_counter()
        fit.run(study, config, seed=args.seed, progress_bar=False)
        end_to_end = time.perf_counter() - start
        print({"fit.run latest end to end s": end_to_end}, flush=True)

    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    lines = [
        f"\n## Fit speed: teacher_v1 NUTS ({date.today().isoformat()}, "
        f"{os.cpu_count()} CPU cores, {platform.machine()})\n",
        f"`benchmarks/fit_speed.py`: bundled simulated study ({n_p} participants, "
        f"{n_actions} actions), population prior, {args.chains} chains × "
        f"({args.warmup} warm-up + {args.draws} draws), seed {args.seed}, float64. "
        f"Compile time = a 1+1-iteration run; sampling = full run − compile. ESS: bulk (and "
        f"the min tail), over mu, tau, every participant's theta (completed), kappa, "
        f"delay_shape and answers_all_prob "
        f"(model version {MODEL_VERSION}). Load average at the end "
        f"{load:.1f} (other jobs share the machine: times are upper bounds).\n",
        "| likelihood | chains | compile s | sampling s | ESS min | ESS median | tail ESS min | "
        "min ESS/s | max R-hat | divergences | mean leapfrog steps per draw |",
        "|---|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in rows:
        lines.append(
            f"| {r['likelihood']} | {r['chain_method']} | {r['compile_s']:.1f} | "
            f"{r['sampling_s']:.1f} | {r['ess_min']:.0f} | {r['ess_median']:.0f} | "
            f"{r['tail_min']:.0f} | "
            f"{r['ess_min'] / r['sampling_s']:.1f} | {r['rhat_max']:.3f} | "
            f"{r['divergences']} | {r['steps_mean']:.1f} |")
    if end_to_end is not None:
        lines.append(f"\n`fit.run` end to end (latest; NUTS incl. compile, prior, predictive "
                     f"checks, DataTree): {end_to_end:.1f} s.")
    text = "\n".join(lines) + "\n"
    print(text)
    if not args.no_write:
        results = HERE / "RESULTS.md"
        if not results.exists():
            results.write_text("# Benchmark results\n")
        with results.open("a", encoding="utf-8") as f:
            f.write(text)


if __name__ == "__main__":
    main()
