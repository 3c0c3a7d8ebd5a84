"""Trace and rank plots of `teachermodel.plots.convergence` from the shared tiny fit: the PNG,
and that each panel shows the posterior draws of the variable it names."""

from __future__ import annotations

import fitted
import numpy as np
import pytest
from matplotlib.colors import to_hex
from pngs import assert_png, capture_figures, legend_texts

from teachermodel.attributes import ATTRIBUTES
from teachermodel.plots import convergence

DRAW = "draw (after warm-up)"


@pytest.fixture(scope="module")
def tiny(tmp_path_factory):
    return fitted.fit(tmp_path_factory)


@pytest.fixture
def figures(monkeypatch):
    return capture_figures(monkeypatch, convergence)


def _elements(draws) -> list:
    """The attributes of a population variable (``[None]`` for a scalar one)."""
    return list(draws["attribute"].values) if "attribute" in draws.dims else [None]


def _series(draws) -> dict:
    """``{(chain, attribute or None): that chain's draws}`` of a population variable."""
    draws = draws.transpose("chain", "draw", ...)
    return {
        (int(c), a): draws.sel(chain=c, **({"attribute": a} if a else {})).values
        for c in draws["chain"].values
        for a in _elements(draws)
    }


def _which(line, expected: dict, x=None):
    """The key of the one value of ``expected`` equal to ``line``'s y data (``x`` given: the
    values are functions, evaluated at ``x``)."""
    keys = [
        k
        for k, v in expected.items()
        if np.allclose(line.get_ydata(), v if x is None else v(x), equal_nan=True)
    ]
    assert len(keys) == 1, keys
    return keys[0]


def _legend(chains, attributes=(), divergent=0) -> list[str]:
    """The chain legend of `convergence._chain_legend`: attributes, chains, divergences."""
    return (
        [*attributes]
        + [f"chain {c}" for c in chains]
        + [f"divergent transition ({divergent})"] * (divergent > 0)
    )


def _assert_trace(fig, tree, variables):
    """One density and one trace panel per variable of ``variables``; each trace line is
    one chain's draws of one element of it, every element and chain drawn once, colour =
    attribute and line style = chain throughout, as the legend says."""
    post = tree["posterior"]
    titles = [ax.get_title(loc="left") for ax in fig.axes if ax.get_title(loc="left")]
    assert [t.split(":")[0] for t in titles] == variables
    styles, colors = {}, {}
    for v in variables:
        series = _series(post[v])
        (dist,) = [ax for ax in fig.axes if ax.get_title(loc="left").startswith(f"{v}:")]
        (trace,) = [ax for ax in fig.axes if ax.get_ylabel() == v and ax.get_xlabel() == DRAW]
        assert dist.get_xlabel() == v and len(dist.lines) == len(series)  # a density each
        shown = []
        for line in trace.lines:
            np.testing.assert_array_equal(line.get_xdata(), post["draw"].values)
            chain, attribute = _which(line, series)
            shown.append((chain, attribute))
            styles.setdefault(chain, set()).add(line.get_linestyle())
            if attribute is not None:
                colors.setdefault(attribute, set()).add(to_hex(line.get_color()))
        assert sorted(shown, key=str) == sorted(series, key=str)
    for aes in (styles, colors):
        assert all(len(s) == 1 for s in aes.values())
        assert len(set().union(*aes.values())) == len(aes)  # one per chain / attribute
    assert sorted(colors) == (sorted(ATTRIBUTES) if colors else [])
    divergent = int(tree["sample_stats"]["diverging"].sum())
    assert legend_texts(fig.legends[0]) == _legend(
        sorted(styles), ATTRIBUTES if colors else (), divergent
    )


def _delta_ecdf(draws) -> dict:
    """Per chain: ``x ->`` the ECDF at ``x`` of the chain's fractional ranks among all
    chains' draws (ties broken in draw order, as arviz-stats does) minus ``x``."""
    values = draws.transpose("chain", "draw").values
    ranks = np.empty(values.size)
    ranks[np.argsort(values.ravel(), kind="stable")] = np.arange(1, values.size + 1)
    ranks = ranks.reshape(values.shape) / values.size
    return {
        int(c): (lambda x, r=r: (r[None, :] <= np.asarray(x)[:, None]).mean(1) - x)
        for c, r in zip(draws["chain"].values, ranks, strict=True)
    }


def _assert_rank(fig, tree, variables):
    """One panel per element of each variable of ``variables`` (titled ``variable`` or
    ``variable\\nattribute``), each with one Δ-ECDF line per chain of that element's ranks,
    in the chain's legend colour."""
    post = tree["posterior"]
    panels = {ax.get_title(): ax for ax in fig.axes if ax.get_title()}
    expected = {
        (v if a is None else f"{v}\n{a}"): (v, a) for v in variables for a in _elements(post[v])
    }
    assert sorted(panels) == sorted(expected)
    chains = [int(c) for c in post["chain"].values]
    legend = fig.legends[0]
    assert legend_texts(legend) == _legend(chains)
    colors = dict(
        zip(
            legend_texts(legend),
            (to_hex(h.get_color()) for h in legend.legend_handles),
            strict=True,
        )
    )
    for title, (v, a) in expected.items():
        curves = _delta_ecdf(post[v] if a is None else post[v].sel(attribute=a))
        lines = panels[title].lines
        shown = [_which(line, curves, x=line.get_xdata()) for line in lines]
        assert sorted(shown) == chains
        for c, line in zip(shown, lines, strict=True):
            assert to_hex(line.get_color()) == colors[f"chain {c}"]


CHECKS = {"trace": _assert_trace, "rank": _assert_rank}


def test_population_variables(tiny):
    names = convergence.population_variables(tiny.tree)
    assert names[:7] == [
        "mu",
        "tau",
        "kappa_mean",
        "kappa_sd",
        "delay_shape_mean",
        "delay_shape_sd",
        "stray_rate",
    ]
    assert {"report_alpha", "report_beta", "report_omega"} <= set(names)  # calibrated fit
    post = tiny.tree["posterior"]
    assert all("participant" not in post[v].dims for v in names)


@pytest.mark.parametrize("kind", ["trace", "rank"])
def test_convergence_figures(kind, tiny, tmp_path, figures):
    path = getattr(convergence, kind)(tiny.tree, tmp_path / f"{kind}.png")
    assert path == tmp_path / f"{kind}.png"
    assert_png(path)
    (fig,) = figures
    CHECKS[kind](fig, tiny.tree, convergence.population_variables(tiny.tree))


@pytest.mark.parametrize("kind", ["trace", "rank"])
def test_chosen_variables(kind, tiny, tmp_path, figures):
    variables = ["mu", "delay_shape_mean"]
    assert_png(getattr(convergence, kind)(tiny.tree, tmp_path / "t.png", var_names=variables))
    (fig,) = figures
    CHECKS[kind](fig, tiny.tree, variables)
