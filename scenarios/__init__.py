"""Command lines: run, generate, benchmark, sweep."""
