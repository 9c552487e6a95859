"""Evaluation: switch protocol (Sec. III-A, V-A), measurements and reports."""
