"""Throughput of the §4b process (`teachermodel.feedback`): sampling, and log-density with
gradient for both likelihoods, at a few batch sizes (sessions of 40 actions, 1.2 s apart).

Prints a table and replaces its section of ``benchmarks/RESULTS.md``. Run on demand:
``.venv/bin/python benchmarks/feedback_throughput.py [--quick]``.
"""

from __future__ import annotations

import os
import statistics
import sys
import time
from pathlib import Path

os.environ.setdefault("JAX_PLATFORMS", "cpu")

import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402

import teachermodel  # noqa: E402
from teachermodel import feedback as fb  # noqa: E402

sys.path.insert(0, str(Path(__file__).parent))
import report  # noqa: E402

N_ACTIONS, STEPS, STEP_SECONDS = 5, 40, 1.2
ATTRS = fb.Attributes(0.7, 0.5, 0.6, 0.45, 0.85)
KAPPA, SIGMA = 8.0, 0.4
MAX_DELAY = 8.0  # s: the fit spec's default attribution.max_delay


def median_seconds(fn, *args, repeats, budget=3.0):
    """Median wall time of ``repeats`` calls after compiling (at least 3 within ``budget`` s)."""
    jax.block_until_ready(fn(*args))  # compile
    times = []
    while len(times) < repeats and (len(times) < 3 or sum(times) < budget):
        start = time.perf_counter()
        jax.block_until_ready(fn(*args))
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def batch(n_sessions, key):
    rank = jax.random.randint(key, (n_sessions, STEPS), 0, N_ACTIONS) / (N_ACTIONS - 1)
    t = jnp.arange(STEPS) * STEP_SECONDS + jnp.zeros((n_sessions, 1))
    return rank, t


def sampling(n_sessions, repeats):
    rank, t = batch(n_sessions, jax.random.key(0))
    attrs = fb.Attributes(*(jnp.full(n_sessions, a) for a in ATTRS))
    fn = jax.jit(
        lambda k: fb.sample_presses(
            k,
            attrs,
            KAPPA,
            SIGMA,
            rank,
            t,
            N_ACTIONS,
            stray_rate=1e-3,
            duration=STEP_SECONDS,
            max_strays=4,
        )
    )
    return n_sessions * STEPS / median_seconds(fn, jax.random.key(1), repeats=repeats)


def likelihoods(n_sessions, repeats):
    rank, t = batch(n_sessions, jax.random.key(0))
    p = fb.sample_presses(
        jax.random.key(2),
        ATTRS,
        KAPPA,
        SIGMA,
        rank,
        t,
        N_ACTIONS,
        stray_rate=1e-3,
        duration=STEP_SECONDS,
        max_strays=4,
    )
    params = (
        fb.Attributes(*(jnp.full(n_sessions, a) for a in ATTRS)),
        jnp.full(n_sessions, KAPPA),
        jnp.full(n_sessions, SIGMA),
    )
    stats = fb.latest_statistics(rank, t, p.time, p.value, N_ACTIONS, press_mask=p.mask)
    rates = {}

    band = fb.attribution_band(t, p.time, press_mask=p.mask, max_delay=MAX_DELAY)

    def per_press(fn, **kw):
        def loss(params):
            attrs, kappa, sigma = params
            return fn(
                attrs, kappa, sigma, rank, t, p.time, p.value, N_ACTIONS, press_mask=p.mask, **kw
            ).sum()

        return loss

    def from_statistics(params):
        attrs, kappa, sigma = params
        return fb.log_density_latest_from_statistics(stats, attrs, kappa, sigma, N_ACTIONS).sum()

    for name, loss in [
        ("latest", per_press(fb.log_density_latest)),
        ("latest (statistics)", from_statistics),
        ("attribution", per_press(fb.log_density_attribution, max_delay=MAX_DELAY, band=band)),
    ]:
        fn = jax.jit(jax.value_and_grad(loss))
        rates[name] = n_sessions * STEPS / median_seconds(fn, params, repeats=repeats)
    return rates, p.time.shape[-1], band


def main(quick: bool) -> None:
    sizes = [1, 100, 1000] if quick else [1, 10, 100, 1000, 10000]
    repeats = 5 if quick else 21
    rows = []
    for n_sessions in sizes:
        rates, width, band = likelihoods(n_sessions, repeats)
        rows.append((n_sessions, sampling(n_sessions, repeats), rates, width, band))
        r = rows[-1]
        print(
            f"{n_sessions:>6} sessions: sample {r[1]:.3g}  "
            + "  ".join(f"{k} {v:.3g}" for k, v in rates.items())
            + " actions/s",
            flush=True,
        )
    names = list(rows[0][2])
    lines = [
        "JAX on CPU, float64 (the machine is shared, so expect noise). Sessions of "
        f"{STEPS} actions {STEP_SECONDS} s apart, {N_ACTIONS} actions per state, presses padded "
        f"to {rows[0][3]} per session, stray rate 1e-3/s, attribution with max_delay "
        f"{MAX_DELAY:g} s (band {max(r[4] for r in rows)} actions); median of up to {repeats} "
        "jitted calls (at least 3, about 3 s per cell) after compilation. Sampling = "
        "`sample_presses`; the likelihoods are "
        "`jax.value_and_grad` of the summed log-likelihood w.r.t. per-session attributes, "
        "kappa and delay shape. Numbers are actions per second (higher is better).",
        "",
        "| sessions | actions | sample | " + " | ".join(f"{n} + grad" for n in names) + " |",
        "|---:|---:|---:|" + "---:|" * len(names),
    ]
    for n_sessions, sample_rate, rates, _, _ in rows:
        lines.append(
            f"| {n_sessions} | {n_sessions * STEPS} | {sample_rate:.3g} | "
            + " | ".join(f"{rates[n]:.3g}" for n in names)
            + " |"
        )
    report.write_section("Feedback throughput", "\n".join(lines))
    print(f"wrote its section of {report.RESULTS}")


if __name__ == "__main__":
    teachermodel.configure()  # float64
    main("--quick" in sys.argv[1:])
