"""What is specific to the paper: its scenarios, criteria, figure layouts and studies."""
