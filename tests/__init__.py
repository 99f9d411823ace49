"""Test suite of slungload."""
