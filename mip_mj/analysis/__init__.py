"""Linear analysis of a scenario's sampled-data loop, with no simulation: the closed loop and
its modes (:mod:`.stability`), the ±X % box's corners (:mod:`.sampled_loop`) and the
robust margin over the whole box (:mod:`.robust_margin`)."""
