"""Causeway core: the paper's math and scheduler, importable without ROS.

Module map (see ../shared/DESIGN.md §3): ``geometry`` (Eq. 5, 12-15), ``state`` (Eq. 2-3,
Sec. III-B), ``targets`` (Sec. IV-A, Eq. 17), ``schedule`` (Sec. IV-B), ``write`` (Eq. 6-11, 16),
``policies`` (frozen-policy adapters), ``baselines`` (Sec. V-A), ``eval`` (Sec. III-C-E, V).
Heavy dependencies (torch, lerobot, pinocchio) are imported only by the modules that need them.
"""

__version__ = "0.1.0"
