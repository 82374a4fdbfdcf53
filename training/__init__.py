"""UniLegs."""
