"""Analysis of runs by role, for any model: metrics, declared criteria."""
