"""Valid but unusual studies fit (tiny fits), and their posterior files hold no NaN draws.

Decided per case (the README's reliability section lists them):

- a participant with no presses — fits (frequency is learnt to be low);
- one session per participant — fits;
- one rank level (every action optimal) — fits (strictness is then informed by the prior
  only);
- all presses +1 — fits (bias is learnt to be high);
- no presses at all (a header-only ``presses.csv``) — fits (every attribute but frequency
  from the prior).

NaN appears in a posterior file only where it means "undefined" or "not reported", never in
a draw: the §4a statistics of ``observed_data`` and of the predictive groups are NaN where
the statistic is undefined (as in ``extract``: strictness without any net −1 action, delay
without any press), and ``observed_data.self_report`` is NaN where a value was left blank.
"""

from __future__ import annotations

import numpy as np
import pytest
from hostile import BASE

from teachermodel.model import fit_study, make_config, posterior
from teachermodel.study import logs

#: groups whose every value is a draw or a sampler statistic: never NaN
DRAWS = ("posterior", "prior", "log_likelihood", "sample_stats")
#: statistics that are NaN where undefined (see extract), and blank self-reports
UNDEFINED = {"strictness", "delay", "self_report", "accuracy", "bias"}


def _variants():
    base = logs.load(BASE)
    a, p, r = base.actions, base.presses, base.self_reports
    return {
        # p03 gives no presses, and everybody has one session only
        "no presses for one participant, one session": (
            a[a["session"] == "1"],
            p[(p["participant"] != "p03") & (p["session"] == "1")],
            r,
        ),
        # every action optimal and every press +1
        "one rank level, all presses +1": (a.assign(rank=1.0, optimal=True), p.assign(value=1), r),
        "no presses at all": (a, p.iloc[:0], None),
    }


@pytest.mark.slow
@pytest.mark.parametrize("name", list(_variants()))
def test_unusual_study_fits_without_nan_draws(name, tmp_path):
    actions, presses, reports = _variants()[name]
    study = logs.load(
        logs.write(tmp_path / "study", actions, presses, reports, logs.load(BASE).config)
    )
    # 500 prior draws, the CLI's default: two of these studies have the shapes of the bundled
    # tiny study, so one compiled prior sampler serves them and test_killed's fits of it
    config = make_config(
        chains=1, warmup=30, draws=30, predictive_draws=5, prior_draws=500, max_tree_depth=6
    )
    path = posterior.save(fit_study(study, config, 0, progress_bar=False), tmp_path / "fit.nc")
    tree = posterior.load(path)
    for group in tree.children:
        for var, values in tree[group].to_dataset(inherit=False).data_vars.items():
            if values.dtype.kind != "f" or not np.isnan(values.values).any():
                continue
            assert group not in DRAWS, f"NaN in {group}/{var}"
            assert var in UNDEFINED, f"NaN in {group}/{var}"
    assert tree["posterior"]["attributes"].sizes["participant"] == len(study.participants)
