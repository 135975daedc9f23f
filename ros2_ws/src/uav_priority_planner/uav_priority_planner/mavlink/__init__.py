"""MAVLink transport: upload a mission to a vehicle, and a simulated vehicle for tests."""
