"""Simulation-based calibration (Talts et al. 2018) of the per-person attributes.

Each replication draws a population and ``--participants`` people from teacher_v2's own
prior (`numpyro.infer.Predictive`, population prior), simulates their presses with the one
§4b sampler (`teachermodel.feedback.sample_presses`) on a fixed design (one session of
``--actions`` actions per person, ranks drawn once on the 5-level grid), fits the `latest`
likelihood with NUTS (``--chains`` × (``--warmup`` + ``--draws``)) and records the rank of
each person's true attribute (F, D, S, B, A) among ``--thin`` evenly spaced posterior
draws.  If the inference is right, the ranks are uniform on 0..thin.  One compiled program
(`sampler`, the replication's data as its arguments) fits every replication: only the first
pays the compiling (≈ 60–80 s here), each further one ≈ 4 s.

`latest` is exact only while a delay stays shorter than the gap to the next action and no
stray press lands before an answer, so its design spaces actions ``--spacing`` seconds apart
(30 s: a delay that long has prior probability below 1e-3) and the stray rate λ is fixed
at 1e-6 per second in both the simulation and the fit (`numpyro.handlers.condition`): this
calibrates the posterior given λ, which is what the per-person attributes need.

``--likelihood attribution`` checks the default fit where it matters: actions 1.3 s apart
(``--spacing 1.3``), so that delays reach the next action, fitted by the assignment sampler
(`teachermodel.model.kernel.AssignmentGibbs`).  The simulator's delays are independent, so
a later action is now and then answered first, and a delay can exceed ``max_delay``; the
FIFO likelihood leaves those out (docs/model.md §8), which this calibration includes.

Writes ``benchmarks/figures/sbc.png`` (``sbc_attribution.png``; rank histograms per
attribute with a 99% band of uniform counts) and the section "Simulation-based calibration"
("Calibration where delays reach the next action") of RESULTS.md (a χ² test of uniformity
per attribute over ``--bins`` bins).  Usage::

    python benchmarks/sbc.py [--replications 100] [--participants 8] [--actions 40]
        [--likelihood latest|attribution] [--spacing S]
        [--chains 2 --warmup 200 --draws 200] [--thin 99] [--seed 0] [--no-write]
"""

from __future__ import annotations

import argparse
import time
from functools import partial
from pathlib import Path

HERE = Path(__file__).parent
STRAY_RATE = 1e-6


def design(participants: int, actions: int, spacing: float, seed: int):
    """One session of ``actions`` actions per person, random ranks on the 5-level grid."""
    import jax.numpy as jnp
    import numpy as np

    from teachermodel.study.arrays import SessionActions

    rng = np.random.default_rng(seed)
    rank = rng.integers(0, 5, (participants, actions)) / 4.0
    t = np.broadcast_to(np.arange(actions) * spacing, rank.shape)
    return SessionActions(
        rank=jnp.asarray(rank),
        t_start=jnp.asarray(t),
        duration=jnp.full(rank.shape, 1.2),
        optimal=jnp.asarray(rank == 1.0),
        action_mask=jnp.ones(rank.shape, bool),
        session_participant=jnp.arange(participants),
        report_value=jnp.full((participants, 5), 0.5),
        report_observed=jnp.zeros((participants, 5), bool),
        participants=tuple(f"P{p}" for p in range(participants)),
        sessions=tuple(f"S{p}" for p in range(participants)),
        n_actions=5,
        has_reports=False,
    )


def sampler(kernel, args):
    """One compiled program for every replication: ``fit(key, *model_args)`` → the draws
    of the attributes [chains × draws, participants, 5], chain after chain.

    What `MCMC.run` does for one chain — ``kernel.init``, then ``warmup + draws``
    iterations of ``kernel.sample`` in `numpyro.util.fori_collect`, keeping the constrained
    values of the last ``draws`` — with the model's arguments as arguments of the program,
    mapped over the chains by one `jax.pmap` (`jax.vmap` with fewer devices than chains).
    `MCMC.run` cannot serve: with parallel chains it maps a new ``functools.partial`` that
    holds the arguments as constants, so every run traces, lowers and compiles the whole
    program again (``jit_model_args`` only makes them arguments of the inner loop), and the
    persistent cache cannot hit across replications (the constants differ).  The draws are
    `MCMC.run`'s up to rounding (the two compiled programs round differently in the last
    bits, which the chains amplify; docs/notes/2026-12-25-sbc.md).

    Parameters
    ----------
    kernel
        The NUTS or `teachermodel.model.kernel.AssignmentGibbs` kernel of the model.
    args
        The command line's ``chains``, ``warmup`` and ``draws``.

    Returns
    -------
    callable
        ``fit(key, *model_args)``, jitted once for all data of the same shapes.
    """
    import jax
    from numpyro.util import fori_collect

    def chain(key, model_args):
        state = kernel.init(key, args.warmup, None, model_args, {})
        constrain = kernel.postprocess_fn(model_args, {})
        return fori_collect(
            args.warmup,
            args.warmup + args.draws,
            lambda s: kernel.sample(s, model_args, {}),
            state,
            transform=lambda s: constrain(s.z)["attributes"],
            progbar=False,
        )

    if jax.local_device_count() >= args.chains:
        mapped = jax.pmap(chain, in_axes=(0, None))
    else:
        mapped = jax.jit(jax.vmap(chain, in_axes=(0, None)))

    def fit(key, *model_args):
        draws = mapped(jax.random.split(key, args.chains), model_args)
        return draws.reshape(-1, *draws.shape[2:])

    return fit


def ranks(args) -> tuple:
    """[replications, participants, 5] ranks of the true attributes, and the seconds per
    replication [replications] (the first includes compiling)."""
    import jax
    import numpy as np
    from numpyro.handlers import condition
    from numpyro.infer import NUTS, Predictive, init_to_median

    from teachermodel import feedback
    from teachermodel.model.kernel import AssignmentGibbs
    from teachermodel.model.spec import load
    from teachermodel.model.teacher_v2 import teacher_v2
    from teachermodel.runtime import use_compilation_cache

    use_compilation_cache()
    d = design(args.participants, args.actions, args.spacing, args.seed)
    spec = load()
    model = condition(
        partial(teacher_v2, config=spec, likelihood=args.likelihood), {"stray_rate": STRAY_RATE}
    )
    prior = jax.jit(Predictive(model, num_samples=1))
    kernel = NUTS(model, init_strategy=init_to_median(num_samples=15), target_accept_prob=0.9)
    max_delay = spec.attribution.max_delay
    # the widest band any press could need on this design (a press just after an action)
    band = feedback.attribution_band(d.t_start, d.t_start + 1e-9, max_delay=max_delay)
    if args.likelihood == "attribution":
        kernel = AssignmentGibbs(kernel)
    fit = sampler(kernel, args)
    keep = np.linspace(0, args.chains * args.draws - 1, args.thin).round().astype(int)
    out = np.zeros((args.replications, args.participants, 5), dtype=int)
    seconds = np.zeros(args.replications)
    for r in range(args.replications):
        start = time.perf_counter()
        k_prior, k_sim, k_fit = jax.random.split(
            jax.random.fold_in(jax.random.key(args.seed), r), 3
        )
        attrs, model_args = replication(k_prior, k_sim, d, prior, args.likelihood, band, max_delay)
        draws = np.asarray(fit(k_fit, *model_args))[keep]
        out[r] = (draws < attrs[None]).sum(0)
        seconds[r] = time.perf_counter() - start
        if (r + 1) % 10 == 0 or r < 3:
            print(
                f"replication {r + 1}/{args.replications}: {seconds[r]:.1f} s "
                f"({seconds.sum():.0f} s in all)",
                flush=True,
            )
    return out, seconds


def replication(k_prior, k_sim, d, prior, likelihood: str, band: int, max_delay: float):
    """One replication's true attributes [participants, 5] (NumPy) and the fit's model
    arguments: truth from the prior, presses from `teachermodel.feedback.sample_presses`."""
    import numpy as np

    from teachermodel import feedback

    truth = prior(k_prior, d)
    attrs = np.asarray(truth["attributes"])[0]
    presses = feedback.sample_presses(
        k_sim,
        feedback.Attributes(*attrs.T),
        truth["kappa"][0],
        truth["delay_shape"][0],
        d.rank,
        d.t_start,
        5,
        0.0,
        mask=d.action_mask,
        duration=d.duration,
    )
    sessions = (d.rank, d.t_start, presses.time, presses.value)
    masks = {"action_mask": d.action_mask, "press_mask": presses.mask}
    stats = feedback.latest_statistics(*sessions, 5, **masks)
    if likelihood == "latest":
        return attrs, (d, stats)
    data = feedback.prepare_attribution(*sessions, **masks, max_delay=max_delay, band=band)
    return attrs, (d, stats, data)


def draw(ranks_, thin: int, bins: int, path: Path, likelihood: str) -> Path:
    """Rank histograms per attribute with the 99% band of uniform bin counts."""
    import numpy as np
    from scipy.stats import binom

    from teachermodel import plots
    from teachermodel.attributes import ATTRIBUTES

    plt = plots.pyplot()
    n = ranks_[..., 0].size
    lo, hi = binom.ppf([0.005, 0.995], n, 1 / bins)
    fig, axes = plt.subplots(1, 5, figsize=(15, 3))
    for k, (ax, name) in enumerate(zip(axes, ATTRIBUTES, strict=True)):
        ax.axhspan(lo, hi, color="0.85")
        ax.axhline(n / bins, color="0.5", lw=0.8)
        ax.hist(
            ranks_[..., k].ravel(),
            bins=np.linspace(0, thin + 1, bins + 1),
            color="tab:blue",
            edgecolor="white",
        )
        ax.set(title=name, xlabel=f"rank of the truth among {thin} draws")
    axes[0].set_ylabel("count")
    fig.suptitle(
        f"SBC of teacher_v2 ({likelihood}): {ranks_.shape[0]} replications × "
        f"{ranks_.shape[1]} people; grey: 99% band of uniform counts",
        fontsize=10,
    )
    fig.tight_layout()
    return plots.save_figure(fig, path)


def main(argv=None) -> None:
    import numpy as np
    from scipy.stats import chisquare

    from teachermodel.attributes import ATTRIBUTES

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--replications", type=int, default=100)
    parser.add_argument("--participants", type=int, default=8)
    parser.add_argument("--actions", type=int, default=40)
    parser.add_argument(
        "--spacing",
        type=float,
        default=None,
        help="seconds between actions (default: 30 for latest, 1.3 for attribution)",
    )
    parser.add_argument("--likelihood", default="latest", choices=["latest", "attribution"])
    parser.add_argument("--chains", type=int, default=2)
    parser.add_argument("--warmup", type=int, default=200)
    parser.add_argument("--draws", type=int, default=200)
    parser.add_argument("--thin", type=int, default=99)
    parser.add_argument("--bins", type=int, default=20)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--no-write", action="store_true", help="print only (no figure)")
    args = parser.parse_args(argv)
    if args.spacing is None:
        args.spacing = 30.0 if args.likelihood == "latest" else 1.3

    result, seconds = ranks(args)
    suffix = "" if args.likelihood == "latest" else f"_{args.likelihood}"
    figure = HERE / "figures" / f"sbc{suffix}.png"
    if not args.no_write:
        figure = draw(result, args.thin, args.bins, figure, args.likelihood)
    edges = np.linspace(0, args.thin + 1, args.bins + 1)
    lines = [
        f"{args.replications} replications × {args.participants} people × {args.actions} "
        f"actions ({args.spacing:g} s apart, λ fixed at {STRAY_RATE:g}/s), "
        f"`{args.likelihood}`{' (the assignment sampler)' * (args.likelihood != 'latest')}, "
        f"{args.chains} × ({args.warmup} + {args.draws}), ranks among {args.thin} evenly "
        f"spaced draws; χ² test of uniform ranks over {args.bins} bins, pooled over people. "
        f"Wall time {seconds.sum():.0f} s (the first replication {seconds[0]:.0f} s with "
        f"compiling, then a median {np.median(seconds[1:]) if len(seconds) > 1 else np.nan:.1f} s"
        f" each). Figure: `{figure.relative_to(HERE)}`.\n",
        "| attribute | ranks | χ² | p |",
        "|---|---|---|---|",
    ]
    for k, name in enumerate(ATTRIBUTES):
        counts = np.histogram(result[..., k].ravel(), bins=edges)[0]
        test = chisquare(counts)
        lines.append(f"| {name} | {counts.sum()} | {test.statistic:.1f} | {test.pvalue:.3f} |")
    text = "\n".join(lines)
    if args.no_write:
        print(text)
    else:
        from report import write_section

        # a name that does not start with the other's (write_section matches prefixes)
        title = (
            "Simulation-based calibration"
            if args.likelihood == "latest"
            else "Calibration where delays reach the next action"
        )
        print(write_section(title, text))


if __name__ == "__main__":
    import teachermodel

    teachermodel.configure(cpu_devices=4)  # before JAX starts: four chains in parallel
    main()
