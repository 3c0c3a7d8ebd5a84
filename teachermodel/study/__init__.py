"""Studies: the three tables of a feedback log, validated, as arrays, and simulated.

`schema` (pandera schemas) → `logs` (load and write a study directory) → `arrays` (the
padded JAX arrays a fit reads) and `extract` (the paper's §4.2 statistics); `population` and
`simulate` make synthetic studies, the bundled one among them.
"""
