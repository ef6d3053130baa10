from tests.worldmodels.conftest import processed  # noqa: F401  (the tiny simulated data, once per session)
