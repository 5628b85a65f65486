"""The paper's quantitative claims against antnav's numbers (`antnav experiment claims`).

One job per module: :mod:`~antnav.claims.report` (the ``claims.json`` types),
:mod:`~antnav.claims.verdicts` (the rule of each kind of claim),
:mod:`~antnav.claims.measures` (what the tables do not keep: colony convergence,
heading change, distance from the path), :mod:`~antnav.claims.wording` (how a change
reads), :mod:`~antnav.claims.global_claims` (Tables 1–2),
:mod:`~antnav.claims.dynamic_claims` (Tables 3–4) and :mod:`~antnav.claims.table`
(``claims.md``).  The command itself is :mod:`antnav.claims_experiment`, which
re-exports every name.
"""
