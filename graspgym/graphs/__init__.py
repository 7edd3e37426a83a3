"""The paper's method on top of the solver: sweeps over the disturbance
direction (:mod:`.sweep`), their graphs (:mod:`.plots`), and the solver
benchmark (:mod:`.bench`)."""
