"""The closed-loop MuJoCo simulation: the runner (plans and scenarios), events detected from
measured quantities, and the log files."""
