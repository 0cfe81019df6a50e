"""The paper's experiments (Sec. VI): Table I, the random square waves, timing, delivery, architecture paths.

They use the controller library (:mod:`htmpc`) and the task planner (:mod:`planner`), so they sit above
both; ``htmpc experiments NAME`` runs them (:mod:`experiments.cli`).
"""
