"""Classical controllers to measure the agents against."""
