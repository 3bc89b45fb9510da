"""The closed-loop simulator and its run log."""
