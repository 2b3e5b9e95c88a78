"""Run metrics, Monte-Carlo sampling of Eq. (5-15) and sensitivity measures."""
