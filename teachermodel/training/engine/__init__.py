"""The vectorised Q-TAMER engine: many training runs in one jitted JAX computation.

Same semantics as the reference loop (:func:`teachermodel.training.reference.train`, agent
:class:`teachermodel.training.qtamer.QTamer`, teacher
:class:`teachermodel.training.wrappers.FeedbackWrapper`), step for step: the env moves by its
transition table (:func:`teachermodel.envs.transition_table`, an outcome drawn as
``categorical_sample`` does, one uniform per step and one per reset), the teacher answers by
:func:`teachermodel.feedback.respond` on the action's rank, a press of delay δ arrives ``floor(δ /
step_seconds)`` steps later, presses pending at an episode's end arrive with its final step, and the
agent decides from four uniforms per step. Given the reference's random numbers the engine
reproduces its run exactly (:func:`replay`, used by the tests): products that enter sums are rounded
as NumPy rounds them (:func:`teachermodel.training.engine.loop.rounded`); only the teacher's delay,
computed by ``respond`` in XLA, may differ from NumPy's in its last bit, which moves a press to
another step only when δ / step_seconds lies within that bit of an integer.

How it is fast (the loop is :mod:`teachermodel.training.engine.loop`, its inputs
:mod:`teachermodel.training.engine.inputs`, the batches :mod:`teachermodel.training.engine.batch`).
One run is a ``lax.while_loop`` over chunks of ``chunk`` steps, each a ``lax.scan`` whose inputs
are all the agent-independent random numbers of the chunk (agent and env uniforms, the teacher's
answer to every rank and the lag of a press), drawn in bulk; a group of runs is a ``lax.map``
(sequential runs keep each run's tables in place; ``vmap`` measured slower). Per step only a
handful of table entries change (one Q entry, ``w + 1`` H entries, two slots of the queue of
delayed presses); teachers without delay get a loop without that queue. Runs are dealt out to all
CPU devices, one ``shard_map`` program compiled once: call
``teachermodel.configure(cpu_devices=os.cpu_count())`` before JAX starts (the CLI does) to get one
device per core.

Randomness: run ``r`` draws from the Philox4x32-10 stream keyed by ``seed_r`` only
(:mod:`teachermodel.training.engine.philox`; step ``g``'s numbers are the two blocks of counter
``(g, 0…1, 0, 0)``, uniforms of 32 bits, see :func:`teachermodel.training.engine.inputs.draw`), so
runs with the same seed share their env, agent and teacher noise across conditions (common random
numbers). The numbers are not those of the reference loop (which uses NumPy generators), and the
teacher's sign comes from one uniform against the probabilities of
:func:`teachermodel.feedback.outcome_probabilities` rather than from ``respond``'s four (the same
law for the one rank a step answers); the two agree in distribution, and exactly under
:func:`replay`, which answers by ``respond`` on the reference's numbers.
"""

from __future__ import annotations

from teachermodel.training.engine.batch import Runs, train
from teachermodel.training.engine.philox import STREAM
from teachermodel.training.engine.tables import Task, task
from teachermodel.training.engine.trace import StepNoise, replay

__all__ = [
    "STREAM",
    "Runs",
    "StepNoise",
    "Task",
    "replay",
    "task",
    "train",
]
