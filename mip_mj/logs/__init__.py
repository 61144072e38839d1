"""Episode log writers and readers (MCAP, Rerun)."""
