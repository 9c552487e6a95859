"""The representation write (paper Sec. IV-A, Eq. 6-11 and 16).

``composition`` is numpy-only (Eq. 16); ``site``, ``objectives`` and ``engine`` need torch and are
imported explicitly by their users, so ``import causeway_core.write`` stays light.
"""
