"""The paper's §4.2 point extraction of the five attributes.

For participant with actions ``i`` (start ``t_i``, duration ``d_i``, rank ``r_i``, optimal or
not) over all their sessions, ``N`` actions in all, and presses ``j`` (time ``τ_j``, value
``φ_j``):

- net feedback ``f_i`` = sign of Σ φ_j over the presses of the same session with
  ``t_i ≤ τ_j ≤ t_i + d_i + 1 s`` (the majority vote; 0 when none or tied).  Windows may
  overlap (when the gap to the next action is under ``d_i + 1 s``); a press in several
  windows then counts in each;
- Frequency = #(f_i ≠ 0) / N;
- Delay = mean over presses of ``τ_j − max{t_i : t_i < τ_j}``, actions of the same session.
  A press no action of its session started strictly before (one before, or exactly at, the
  first action's start) has no delay and is left out of the mean, with a warning;
- Accuracy = #(f_i correct) / N, correct = (optimal ∧ f_i = +1) ∨ (¬optimal ∧ f_i = −1);
- Strictness = ½ (mean r_i over f_i = +1 + mean (1 − r_i) over f_i = −1);
- Bias = ½ + ½ (#(f_i = +1) / N − #(optimal) / N).

Where a formula is undefined (strictness without any +1 or any −1 net feedback, delay without
a press that follows an action) the value is NaN and an `ExtractionWarning` names the
participant and the reason.  Note that the perfect teacher's strictness by this formula is 1
only when its non-optimal actions all have rank 0: it is ½ (1 + mean (1 − r_i)) over them.
"""

from __future__ import annotations

import warnings

import numpy as np
import pandas as pd

from teachermodel.attributes import ATTRIBUTES

__all__ = ["ExtractionWarning", "extract", "net_feedback"]

_SESSION = ["participant", "session"]


class ExtractionWarning(UserWarning):
    """A §4.2 quantity is undefined for a participant (set to NaN) or leaves data out."""


def net_feedback(study) -> tuple[np.ndarray, np.ndarray]:
    """``(net, delay)`` of a `teachermodel.study.logs.Study` (§4.2): the net feedback
    ``f_i ∈ {−1, 0, +1}`` of each action (int, aligned with ``study.actions``) and the delay
    ``τ_j − max{t_i : t_i < τ_j}`` in seconds of each press (float, aligned with
    ``study.presses``; NaN for a press that no action of its session started strictly
    before)."""
    actions, presses = study.actions, study.presses
    start = actions["t_start"].to_numpy(float)
    end = start + actions["duration"].to_numpy(float) + 1.0
    times = presses["t"].to_numpy(float)
    values = presses["value"].to_numpy(int)
    net = np.zeros(len(actions), dtype=int)
    delay = np.full(len(presses), np.nan)
    action_rows = actions.groupby(_SESSION, sort=False).indices
    for key, rows in presses.groupby(_SESSION, sort=False).indices.items():
        rows = rows[np.argsort(times[rows], kind="stable")]
        own = action_rows[key]
        own = own[np.argsort(start[own], kind="stable")]
        tau, t = times[rows], start[own]
        total = np.concatenate([[0], np.cumsum(values[rows])])
        first = np.searchsorted(tau, t, side="left")
        last = np.searchsorted(tau, end[own], side="right")
        net[own] = np.sign(total[last] - total[first])
        latest = np.searchsorted(t, tau, side="left") - 1
        follows = latest >= 0
        delay[rows[follows]] = tau[follows] - t[latest[follows]]
    return net, delay


def extract(study) -> pd.DataFrame:
    """The §4.2 attributes of each participant.

    Parameters
    ----------
    study
        A `teachermodel.study.logs.Study`.

    Returns
    -------
    pandas.DataFrame
        One row per participant, sorted by participant, columns exactly ``participant,
        frequency, delay, strictness, bias, accuracy``; NaN where undefined.

    Warns
    -----
    ExtractionWarning
        For each participant whose strictness or delay is undefined, and for presses left
        out of the delay mean.
    """
    net, delay = net_feedback(study)
    actions = study.actions
    positive, negative = net == 1, net == -1
    optimal = actions["optimal"].to_numpy(bool)
    rank = actions["rank"].to_numpy(float)
    per_action = pd.DataFrame(
        {
            "participant": actions["participant"].to_numpy(),
            "responded": net != 0,
            "correct": (optimal & positive) | (~optimal & negative),
            "positive": positive,
            "optimal": optimal,
            "rank_if_positive": np.where(positive, rank, np.nan),
            "unrank_if_negative": np.where(negative, 1.0 - rank, np.nan),
        }
    )
    by = per_action.groupby("participant", sort=True)
    means = by.mean()
    per_press = pd.DataFrame(
        {"participant": study.presses["participant"].to_numpy(), "delay": delay}
    )
    delays = per_press.groupby("participant")["delay"]
    table = pd.DataFrame(
        {
            "frequency": means["responded"],
            "delay": delays.mean().reindex(means.index),
            "strictness": 0.5 * (means["rank_if_positive"] + means["unrank_if_negative"]),
            "bias": 0.5 + 0.5 * (means["positive"] - means["optimal"]),
            "accuracy": means["correct"],
        }
    )
    _warn_undefined(
        means,
        delays.size().reindex(means.index, fill_value=0),
        delays.count().reindex(means.index, fill_value=0),
    )
    table = table.rename_axis("participant").reset_index()
    return table[["participant", *ATTRIBUTES]]


def _warn_undefined(means: pd.DataFrame, n_presses: pd.Series, n_delays: pd.Series) -> None:
    """One `ExtractionWarning` per participant and reason."""
    for who in means.index[means["rank_if_positive"].isna() | means["unrank_if_negative"].isna()]:
        signs = [
            s
            for s, col in (("+1", "rank_if_positive"), ("-1", "unrank_if_negative"))
            if np.isnan(means.at[who, col])
        ]
        warnings.warn(
            f"participant {who!r}: no action got net feedback {' or '.join(signs)}; "
            "strictness is undefined (NaN)",
            ExtractionWarning,
            stacklevel=3,
        )
    for who in means.index[n_presses == 0]:
        warnings.warn(
            f"participant {who!r}: no presses; delay is undefined (NaN)",
            ExtractionWarning,
            stacklevel=3,
        )
    left_out = (n_presses - n_delays)[(n_presses > 0) & (n_presses > n_delays)]
    for who, count in left_out.items():
        tail = "; delay is undefined (NaN)" if n_delays[who] == 0 else ""
        warnings.warn(
            f"participant {who!r}: {count} press(es) at or before the first action "
            f"start of their session left out of the delay mean{tail}",
            ExtractionWarning,
            stacklevel=3,
        )
