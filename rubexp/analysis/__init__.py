"""Analysis: eccentricity (Jeffcott fit), features, rub-regime classification, contact forces and
the run's friction coefficient."""
