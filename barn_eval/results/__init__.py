"""Results: scoring, intervals, tables, reports (Table I, profiles, safety, seeds, DynaBARN, calibration) and
their figures (results.figures, the only place matplotlib is imported)."""
