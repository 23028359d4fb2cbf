"""pandas safety statistics and reports for co-simulation logs."""
