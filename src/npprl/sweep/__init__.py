"""Seeds and sweeps on Ray Tune (``npprl sweep``) and their report by the
reliable-evaluation standard (``npprl sweep-report``, rliable). Needs the ``sweep`` extra:
``pip install -e ".[sweep]"``."""
