"""Analysis: eccentricity (Jeffcott fit), features and rub-regime classification."""
