"""The reference executor: numpy written from the mathematics, exact for hqp."""
