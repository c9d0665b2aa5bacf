"""Analysis of recorded runs: the one run-figures function and the metrics (:mod:`.metrics`),
the paper's tables (:mod:`.tables`), figures (:mod:`.plots`) and report (:mod:`.report`), the
sensed runs' section (:mod:`.sensing`), ``quadtrack reproduce`` (:mod:`.reproduce`) and the
generated variable tables (:mod:`.variables`)."""
