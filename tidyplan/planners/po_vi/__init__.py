"""``po_vi``: the Bayes-optimal policy under SPEC 8's prior on small homes (docs/observability.md)."""
