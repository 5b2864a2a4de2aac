"""Re-runnable campaigns that are not part of the default test run (see docs/robustness.md)."""
