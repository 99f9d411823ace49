"""Independent reference implementations of the plant used as physics checks by the tests."""
