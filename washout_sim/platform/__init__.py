"""platform stage."""
