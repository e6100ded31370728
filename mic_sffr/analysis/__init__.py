"""One run measured: run_analysis (from the logs), the paper's claims (claims), bodies past an obstacle, two runs compared."""
