"""State and parameter estimators (filterpy)."""
