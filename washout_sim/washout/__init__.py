"""washout stage."""
